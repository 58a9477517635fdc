//! Why zenoh refused a TLS connection. zenoh says so only in its log
//! (`tracing` events of its TLS link, e.g. "invalid peer certificate:
//! UnknownIssuer"), so robopt installs a subscriber that keeps those
//! events: the coordinator prints each refusal of its listener and counts
//! them, a worker whose session failed reads why (a refusal, or no one
//! listening yet).

use std::sync::{Arc, Mutex, OnceLock};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};

/// At most this many refusals are printed (a flood of them is counted).
const PRINTED: usize = 20;

/// At most this many messages are kept (the last ones); all are counted.
const KEPT: usize = 256;

/// What zenoh said about TLS, in order.
#[derive(Debug, Default)]
pub struct TlsEvents {
    state: Mutex<State>,
}

#[derive(Debug, Default)]
struct State {
    /// (sequence number, from the TLS listener's accept loop, message).
    messages: std::collections::VecDeque<(usize, bool, String)>,
    /// Every message so far, and the accept loop's refusals among them.
    seen: usize,
    refused: usize,
    /// Print each refusal as it comes, after this prefix.
    echo: Option<String>,
    printed: usize,
}

impl TlsEvents {
    /// A mark to read what comes after it ([`TlsEvents::reason_since`]).
    pub fn count(&self) -> usize {
        self.state.lock().map_or(0, |s| s.seen)
    }

    /// Connections the TLS listener refused so far (a certificate from
    /// another CA, expired, or none; a peer that hung up in the handshake
    /// or spoke no TLS).
    pub fn refusals(&self) -> usize {
        self.state.lock().map_or(0, |s| s.refused)
    }

    /// From now on, print each refusal on stderr after `prefix` (`None`:
    /// stop printing).
    pub fn echo(&self, prefix: Option<&str>) {
        if let Ok(mut state) = self.state.lock() {
            state.echo = prefix.map(str::to_string);
            state.printed = 0;
        }
    }

    /// What the last failed connection said since `mark`: the last message
    /// that names a certificate, an alert or a handshake, else the last.
    pub fn reason_since(&self, mark: usize) -> Option<String> {
        let state = self.state.lock().ok()?;
        let said: Vec<&String> = state
            .messages
            .iter()
            .filter(|(n, _, _)| *n >= mark)
            .map(|(_, _, m)| m)
            .collect();
        let telling = |m: &&&String| {
            let lower = m.to_ascii_lowercase();
            ["certificate", "alert", "handshake", "hung up"]
                .iter()
                .any(|w| lower.contains(w))
        };
        said.iter().rev().find(telling).or(said.last()).map(|m| (*m).clone())
    }

    fn push(&self, from_listener: bool, message: String) {
        let Ok(mut state) = self.state.lock() else {
            return;
        };
        let n = state.seen;
        state.seen += 1;
        if state.messages.len() == KEPT {
            state.messages.pop_front();
        }
        state.messages.push_back((n, from_listener, message.clone()));
        if !from_listener {
            return;
        }
        state.refused += 1;
        let Some(prefix) = state.echo.clone() else {
            return;
        };
        state.printed += 1;
        match state.printed {
            n if n <= PRINTED => eprintln!("{prefix}{message}"),
            n if n == PRINTED + 1 => eprintln!("{prefix}… (more refusals are counted, not shown)"),
            _ => {}
        }
    }
}

/// The process's TLS events, collected from the first call on; `None` when
/// another tracing subscriber was installed first (then nothing is
/// collected, and callers fall back to zenoh's own error text).
pub fn tls_events() -> Option<&'static Arc<TlsEvents>> {
    static EVENTS: OnceLock<Option<Arc<TlsEvents>>> = OnceLock::new();
    EVENTS
        .get_or_init(|| {
            let events = Arc::new(TlsEvents::default());
            let layer = Collect(Arc::clone(&events));
            tracing::subscriber::set_global_default(tracing_subscriber::registry().with(layer))
                .ok()
                .map(|()| events)
        })
        .as_ref()
}

struct Collect(Arc<TlsEvents>);

impl<S: Subscriber> Layer<S> for Collect {
    fn enabled(&self, metadata: &tracing::Metadata<'_>, _: Context<'_, S>) -> bool {
        metadata.target().starts_with("zenoh") && *metadata.level() <= Level::WARN
    }

    fn max_level_hint(&self) -> Option<tracing::level_filters::LevelFilter> {
        Some(tracing::level_filters::LevelFilter::WARN)
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let mut text = Message(String::new());
        event.record(&mut text);
        let raw = text.0;
        // The TLS listener's accept loop warns of each connection it could
        // not accept, with a hint about open files appended.
        let from_listener = event.metadata().target().starts_with("zenoh_link_tls")
            && raw.contains("Hint: increase the system open file limit");
        // Every other warning is kept too: a worker reads why its session
        // failed from them (a refusal, or no one listening yet).
        self.0.push(from_listener, clean(&raw));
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
        let m = clean("Unable to connect to tls/10.0.0.1:7447! Can not create a new TLS link bound to IpAddress(V4(Ipv4Addr([10, 0, 0, 1]))): Connection refused (os error 111)");
        assert_eq!(m, "Connection refused (os error 111)");
    }
}
