//! Why zenoh refused a TLS connection. zenoh says so only in its log
//! (`tracing` events of its TLS link, e.g. "invalid peer certificate:
//! UnknownIssuer"), so robopt installs a subscriber that keeps those
//! events: the coordinator prints each refusal and counts them, a worker
//! whose session failed says why.

use std::sync::{Arc, Mutex, OnceLock};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};

/// At most this many refusals are printed (a flood of them is counted).
const PRINTED: usize = 20;

/// What zenoh's TLS link reported, in order.
#[derive(Debug, Default)]
pub struct TlsEvents {
    messages: Mutex<Vec<String>>,
    /// Print each as it comes, `robopt: <prefix><message>`.
    echo: Mutex<Option<String>>,
}

impl TlsEvents {
    /// The events so far.
    pub fn messages(&self) -> Vec<String> {
        self.messages.lock().map(|m| m.clone()).unwrap_or_default()
    }

    /// How many there were.
    pub fn count(&self) -> usize {
        self.messages.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// From now on, print each event on stderr after `prefix` (`None`:
    /// stop printing).
    pub fn echo(&self, prefix: Option<&str>) {
        if let Ok(mut echo) = self.echo.lock() {
            *echo = prefix.map(str::to_string);
        }
    }

    fn push(&self, message: String) {
        let Ok(mut messages) = self.messages.lock() else {
            return;
        };
        messages.push(message.clone());
        let seen = messages.len();
        drop(messages);
        if let Some(prefix) = self.echo.lock().ok().and_then(|e| e.clone()) {
            match seen {
                n if n <= PRINTED => eprintln!("{prefix}{message}"),
                n if n == PRINTED + 1 => eprintln!("{prefix}… (more refusals are counted, not shown)"),
                _ => {}
            }
        }
    }
}

/// The process's TLS events, collected from the first call on.
pub fn tls_events() -> &'static Arc<TlsEvents> {
    static EVENTS: OnceLock<Arc<TlsEvents>> = OnceLock::new();
    EVENTS.get_or_init(|| {
        let events = Arc::new(TlsEvents::default());
        let layer = Collect(Arc::clone(&events));
        // Another subscriber already installed (a test harness's) wins; the
        // events are then only not collected.
        let _ = tracing::subscriber::set_global_default(tracing_subscriber::registry().with(layer));
        events
    })
}

struct Collect(Arc<TlsEvents>);

impl<S: Subscriber> Layer<S> for Collect {
    fn enabled(&self, metadata: &tracing::Metadata<'_>, _: Context<'_, S>) -> bool {
        metadata.target().starts_with("zenoh") && *metadata.level() <= Level::WARN
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let mut text = Message(String::new());
        event.record(&mut text);
        let message = clean(&text.0);
        // The TLS link warns only of connections it refused (its accept
        // loop); elsewhere zenoh's warnings count when they are about TLS.
        let from_link = event.metadata().target().starts_with("zenoh_link_tls");
        if from_link || is_refusal(&message) {
            self.0.push(message);
        }
    }
}

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

/// zenoh's wording without its misleading hint, its source locations and
/// the link's address (`… bound to IpAddress(…): `).
fn clean(message: &str) -> String {
    let message = message
        .split(". Hint: increase the system open file limit")
        .next()
        .unwrap_or(message);
    let message = message.split(" at /").next().unwrap_or(message);
    let message = message.split("  at ").next().unwrap_or(message);
    let message = match message.split_once("! ") {
        Some((head, rest)) if head.starts_with("Unable to connect to ") => rest,
        _ => message,
    };
    let message = match message.split_once("Can not create a new TLS link bound to ") {
        Some((_, rest)) => rest.split_once("): ").map_or(rest, |(_, reason)| reason),
        None => message,
    };
    match message.trim() {
        "tls handshake eof" => {
            "the other side hung up in the TLS handshake (it does not trust this side's certificate, or speaks no TLS)"
                .to_string()
        }
        other => other.to_string(),
    }
}

impl TlsEvents {
    /// What the last failed connection said: the last event that names a
    /// certificate, an alert or a handshake, else the last event.
    pub fn reason_since(&self, before: usize) -> Option<String> {
        let said: Vec<String> = self.messages().into_iter().skip(before).collect();
        let telling = |m: &&String| {
            let lower = m.to_ascii_lowercase();
            ["certificate", "alert", "handshake", "eof"]
                .iter()
                .any(|w| lower.contains(w))
        };
        said.iter().rev().find(telling).or(said.last()).cloned()
    }
}

/// An event about a connection that failed its TLS handshake (not one that
/// was accepted, closed or flushed).
fn is_refusal(message: &str) -> bool {
    let lower = message.to_ascii_lowercase();
    ["certificate", "handshake", "alert", "tls", "peer sent no"]
        .iter()
        .any(|w| lower.contains(w))
        && !lower.starts_with("accepted")
        && !lower.starts_with("closing")
        && !lower.contains("flush")
        && !lower.contains("shutdown")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_is_told_without_zenohs_hint() {
        let m = clean("invalid peer certificate: UnknownIssuer. Hint: increase the system open file limit.");
        assert_eq!(m, "invalid peer certificate: UnknownIssuer");
        let m = clean(
            "Unable to connect to tls/127.0.0.1:17448! Can not create a new TLS link bound to IpAddress(V4(Ipv4Addr([127, 0, 0, 1]))): invalid peer certificate: BadSignature at /root/x/unicast.rs:10.",
        );
        assert_eq!(m, "invalid peer certificate: BadSignature");
        assert!(is_refusal(&m));
        assert!(!is_refusal("Accepted TLS connection on 10.0.0.1:7447"));
        assert!(!is_refusal("Closing TLS link: x"));
    }
}
