//! The pool over zenoh, for workers on other hosts: endpoints, credentials,
//! key expressions, the two session configurations, and the messages as
//! bytes.
//!
//! A message crosses the network as the bytes it has in shared memory, cut
//! after its last valid item: the work item a remote worker costs is the
//! very record a local one reads. Those bytes are little-endian; robopt
//! builds on little-endian targets only (x86-64, aarch64), so two hosts
//! never disagree on them.

use std::fmt;
use std::net::{IpAddr, SocketAddr, ToSocketAddrs};
use std::path::{Path, PathBuf};

use bytemuck::Pod;

use crate::messages::{PoolControl, ResultItem, ResultMessage, WorkItem, WorkMessage, WorkerHello, MAX_BATCH_ITEMS};

#[cfg(target_endian = "big")]
compile_error!("robopt's remote messages are little-endian records; big-endian targets are not supported");

/// Zenoh's customary port, the default of `--listen`/`--connect` without one.
pub const DEFAULT_PORT: u16 = 7447;

/// Link lease, ms: a host that sends nothing (not even a keep-alive) for
/// this long is dropped, and its worker counts as dead.
pub const LINK_LEASE_MS: u64 = 2000;

/// Why an endpoint, a credentials file or a zenoh configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    #[error("{flag} {text:?}: {why} (expected tcp/HOST:PORT or tls/HOST:PORT, e.g. tls/10.0.0.1:{DEFAULT_PORT})")]
    Endpoint {
        flag: String,
        text: String,
        why: &'static str,
    },
    #[error("cannot resolve {host}")]
    Resolve {
        host: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{flag} {}: cannot read", path.display())]
    CredentialsUnreadable {
        flag: String,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{flag} {}: {why}", path.display())]
    Credentials { flag: String, path: PathBuf, why: String },
    #[error("{flag} {}: {why}", path.display())]
    Tls { flag: String, path: PathBuf, why: String },
    /// The message names the key, never the value (one is a password).
    #[error("zenoh configuration {key}")]
    Config {
        key: String,
        #[source]
        source: zenoh::Error,
    },
}

/// How a link crosses the network: plain TCP, or TLS over TCP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    Tcp,
    Tls,
}

impl Scheme {
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Tcp => "tcp",
            Scheme::Tls => "tls",
        }
    }
}

/// A zenoh endpoint, `tcp/HOST:PORT` or `tls/HOST:PORT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    scheme: Scheme,
    host: String,
    port: u16,
}

impl Endpoint {
    /// Parses `tcp/HOST:PORT` or `tls/HOST:PORT` (`tcp/[v6]:PORT` for
    /// IPv6); `flag` names the option in errors.
    pub fn parse(text: &str, flag: &str) -> Result<Endpoint, RemoteError> {
        let bad = |why: &'static str| RemoteError::Endpoint {
            flag: flag.to_string(),
            text: text.to_string(),
            why,
        };
        let (scheme, address) = match (text.strip_prefix("tcp/"), text.strip_prefix("tls/")) {
            (Some(address), _) => (Scheme::Tcp, address),
            (_, Some(address)) => (Scheme::Tls, address),
            _ => return Err(bad("only tcp/ and tls/ endpoints are supported")),
        };
        let Some((host, port)) = address.rsplit_once(':') else {
            return Err(bad("no port"));
        };
        let port: u16 = port
            .parse()
            .map_err(|_| bad("the port is not a number from 0 to 65535"))?;
        let host = match host.strip_prefix('[') {
            Some(inner) => inner
                .strip_suffix(']')
                .filter(|h| h.parse::<std::net::Ipv6Addr>().is_ok())
                .ok_or_else(|| bad("not an IPv6 address in brackets"))?,
            None => host,
        };
        let valid_name = !host.is_empty()
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-'))
            || host.parse::<std::net::Ipv6Addr>().is_ok() && address.starts_with('[');
        if !valid_name {
            return Err(bad("not a host name or address"));
        }
        Ok(Endpoint {
            scheme,
            host: host.to_string(),
            port,
        })
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// Only this host can reach it: a loopback address or `localhost`.
    pub fn is_loopback(&self) -> bool {
        match self.host.parse::<IpAddr>() {
            Ok(ip) => ip.is_loopback(),
            Err(_) => self.host.eq_ignore_ascii_case("localhost"),
        }
    }

    /// The addresses the host name resolves to.
    pub fn socket_addrs(&self) -> Result<Vec<SocketAddr>, RemoteError> {
        (self.host.as_str(), self.port)
            .to_socket_addrs()
            .map(|a| a.collect())
            .map_err(|source| RemoteError::Resolve {
                host: self.host.clone(),
                source,
            })
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let scheme = self.scheme.name();
        if self.host.contains(':') {
            write!(f, "{scheme}/[{}]:{}", self.host, self.port)
        } else {
            write!(f, "{scheme}/{}:{}", self.host, self.port)
        }
    }
}

/// A `user:password` pair read from a credentials file.
#[derive(Clone)]
pub struct Credentials {
    pub user: String,
    password: String,
    pub path: PathBuf,
}

impl fmt::Debug for Credentials {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Credentials")
            .field("user", &self.user)
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Credentials {
    /// Reads the file: exactly one non-empty line `user:password`, neither
    /// part empty, no white space around them. The password is never shown.
    pub fn load(path: &Path, flag: &str) -> Result<Credentials, RemoteError> {
        let refuse = |why: String| RemoteError::Credentials {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|source| RemoteError::CredentialsUnreadable {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            source,
        })?;
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        let [line] = lines.as_slice() else {
            return Err(refuse(format!(
                "holds {} non-empty lines; it must hold exactly one, user:password",
                lines.len()
            )));
        };
        let Some((user, password)) = line.split_once(':') else {
            return Err(refuse("the line has no ':'; it must be user:password".to_string()));
        };
        if user.is_empty() || password.is_empty() {
            return Err(refuse(
                "the user or the password is empty; the line must be user:password".to_string(),
            ));
        }
        if user.trim() != user || password.trim() != password {
            return Err(refuse(
                "white space around the user or the password; the line must be user:password".to_string(),
            ));
        }
        Ok(Credentials {
            user: user.to_string(),
            password: password.to_string(),
            path: path.to_path_buf(),
        })
    }
}

/// A `--tls DIR`: the certificate of the certificate authority both sides
/// trust (`ca.pem`), and this side's certificate and private key
/// (`cert.pem`, `key.pem`), as `robopt certs issue` writes them. The key
/// must be readable by its owner only.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub dir: PathBuf,
    pub ca: PathBuf,
    /// This side's certificate and key; a worker without them is refused by
    /// the coordinator, which asks every worker for one.
    pub identity: Option<(PathBuf, PathBuf)>,
}

impl TlsFiles {
    pub const CA: &'static str = "ca.pem";
    pub const CERTIFICATE: &'static str = "cert.pem";
    pub const KEY: &'static str = "key.pem";

    /// Reads the folder: `ca.pem` must hold a certificate, and `cert.pem`
    /// and `key.pem` are there both or neither (both with `identity`
    /// required); every problem names the file.
    pub fn load(dir: &Path, flag: &str, identity_required: bool) -> Result<TlsFiles, RemoteError> {
        let refuse = |path: &Path, why: String| RemoteError::Tls {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            why,
        };
        let dir = dir
            .canonicalize()
            .map_err(|e| refuse(dir, format!("cannot open the folder: {e}")))?;
        let pem = |name: &str, label: &str| -> Result<Option<PathBuf>, RemoteError> {
            let path = dir.join(name);
            match std::fs::read_to_string(&path) {
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                Err(e) => Err(refuse(&path, format!("cannot read it: {e}"))),
                Ok(text) if text.contains(&format!("-----BEGIN {label}")) => Ok(Some(path)),
                Ok(_) => Err(refuse(&path, format!("holds no PEM {label} (-----BEGIN {label}…)"))),
            }
        };
        let ca = pem(Self::CA, "CERTIFICATE")?.ok_or_else(|| {
            refuse(
                &dir.join(Self::CA),
                "missing: the folder needs the certificate authority's ca.pem (robopt certs issue writes it)"
                    .to_string(),
            )
        })?;
        let certificate = pem(Self::CERTIFICATE, "CERTIFICATE")?;
        let key = pem(Self::KEY, "PRIVATE KEY")?;
        let identity = match (certificate, key) {
            (Some(certificate), Some(key)) => {
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    let mode = std::fs::metadata(&key)
                        .map_err(|e| refuse(&key, format!("cannot read it: {e}")))?
                        .permissions()
                        .mode();
                    if mode & 0o077 != 0 {
                        return Err(refuse(
                            &key,
                            format!(
                                "readable by others (mode {:o}): a private key must be its owner's alone; chmod 600 it",
                                mode & 0o777
                            ),
                        ));
                    }
                }
                Some((certificate, key))
            }
            (None, None) => None,
            (Some(_), None) => {
                return Err(refuse(&dir.join(Self::KEY), "missing beside cert.pem".to_string()));
            }
            (None, Some(_)) => {
                return Err(refuse(
                    &dir.join(Self::CERTIFICATE),
                    "missing beside key.pem".to_string(),
                ));
            }
        };
        if identity.is_none() && identity_required {
            return Err(refuse(
                &dir.join(Self::CERTIFICATE),
                "missing: this side needs its own certificate and key (robopt certs issue DIR --name NAME)".to_string(),
            ));
        }
        Ok(TlsFiles { dir, ca, identity })
    }
}

/// Key expressions. Hello, control and the liveliness tokens keep their
/// names across versions (like their layouts), so a worker of another
/// version is told why it is refused; work and results carry the version.
pub mod keys {
    use crate::PROTOCOL_VERSION;

    pub const HELLO: &str = "robopt/hello";
    pub const CONTROL: &str = "robopt/control";
    /// The coordinator's liveliness token: its workers leave when it goes.
    pub const COORDINATOR: &str = "robopt/coordinator";
    /// Every worker's liveliness token.
    pub const WORKERS: &str = "robopt/worker/*";

    pub fn worker(id: u64) -> String {
        format!("robopt/worker/{id:016x}")
    }

    pub fn work(id: u64) -> String {
        format!("robopt/v{PROTOCOL_VERSION}/work/{id:016x}")
    }

    /// The problem of each run, for one worker.
    pub fn problem(id: u64) -> String {
        format!("robopt/v{PROTOCOL_VERSION}/problem/{id:016x}")
    }

    pub fn results(id: u64) -> String {
        format!("robopt/v{PROTOCOL_VERSION}/results/{id:016x}")
    }

    pub fn all_results() -> String {
        format!("robopt/v{PROTOCOL_VERSION}/results/*")
    }

    /// The worker id a worker token or results key ends with.
    pub fn worker_of(key: &str) -> Option<u64> {
        let (_, id) = key.rsplit_once('/')?;
        if id.len() != 16 {
            return None;
        }
        u64::from_str_radix(id, 16).ok()
    }
}

/// Sets one key of a zenoh configuration; the message names the key (not
/// the value, which may be a password).
fn set(config: &mut zenoh::Config, key: &str, json5: &str) -> Result<(), RemoteError> {
    config.insert_json5(key, json5).map_err(|source| RemoteError::Config {
        key: key.to_string(),
        source,
    })
}

fn base_config(mode: &str, lease_ms: u64) -> Result<zenoh::Config, RemoteError> {
    let mut config = zenoh::Config::default();
    set(&mut config, "mode", &format!("{mode:?}"))?;
    set(&mut config, "scouting/multicast/enabled", "false")?;
    set(&mut config, "scouting/gossip/enabled", "false")?;
    // No scouting to wait for: open returns at once (500 ms otherwise).
    set(&mut config, "scouting/delay", "0")?;
    set(&mut config, "transport/link/tx/lease", &lease_ms.to_string())?;
    set(&mut config, "transport/link/tx/keep_alive", "4")?;
    Ok(config)
}

/// A path as a JSON5 string.
fn quoted(path: &Path) -> String {
    format!("{:?}", path.display().to_string())
}

/// TLS on `config`'s links: the CA both sides trust, this side's
/// certificate and key as listener or connector, and a certificate asked of
/// the other side too (mutual authentication).
fn set_tls(config: &mut zenoh::Config, tls: &TlsFiles, side: &str) -> Result<(), RemoteError> {
    set(config, "transport/link/tls/root_ca_certificate", &quoted(&tls.ca))?;
    if let Some((certificate, key)) = &tls.identity {
        // A connector without a certificate connects without one (and is
        // refused by the coordinator, which asks for one).
        set(config, "transport/link/tls/enable_mtls", "true")?;
        set(
            config,
            &format!("transport/link/tls/{side}_certificate"),
            &quoted(certificate),
        )?;
        set(config, &format!("transport/link/tls/{side}_private_key"), &quoted(key))?;
    }
    Ok(())
}

/// The coordinator's session: a router listening on `listen`, admitting
/// only sessions that authenticate against the credentials file, and over
/// TLS only workers whose certificate the CA of `tls` signed.
pub fn coordinator_config(
    listen: &Endpoint,
    credentials: Option<&Credentials>,
    tls: Option<&TlsFiles>,
) -> Result<zenoh::Config, RemoteError> {
    let mut config = base_config("router", LINK_LEASE_MS)?;
    if let Some(tls) = tls {
        set_tls(&mut config, tls, "listen")?;
    }
    set(&mut config, "listen/endpoints", &format!("[{:?}]", listen.to_string()))?;
    set(&mut config, "connect/endpoints", "[]")?;
    if let Some(credentials) = credentials {
        let path = credentials
            .path
            .canonicalize()
            .map_err(|source| RemoteError::CredentialsUnreadable {
                flag: "--credentials".to_string(),
                path: credentials.path.clone(),
                source,
            })?;
        set(
            &mut config,
            "transport/auth/usrpwd/dictionary_file",
            &format!("{:?}", path.display().to_string()),
        )?;
    }
    Ok(config)
}

/// A remote worker's session: a client of the coordinator at `connect`;
/// over TLS it accepts only a coordinator whose certificate the CA of `tls`
/// signed for the endpoint's host.
pub fn worker_config(
    connect: &Endpoint,
    credentials: Option<&Credentials>,
    tls: Option<&TlsFiles>,
) -> Result<zenoh::Config, RemoteError> {
    let mut config = base_config("client", LINK_LEASE_MS)?;
    if let Some(tls) = tls {
        set_tls(&mut config, tls, "connect")?;
        set(&mut config, "transport/link/tls/verify_name_on_connect", "true")?;
    }
    set(
        &mut config,
        "connect/endpoints",
        &format!("[{:?}]", connect.to_string()),
    )?;
    if let Some(credentials) = credentials {
        set(
            &mut config,
            "transport/auth/usrpwd/user",
            &format!("{:?}", credentials.user),
        )?;
        set(
            &mut config,
            "transport/auth/usrpwd/password",
            &format!("{:?}", credentials.password),
        )?;
    }
    Ok(config)
}

/// Declares a publisher the one way robopt publishes: blocking rather than
/// dropping when the link is congested (no message may be lost; the
/// dispatcher's credits bound what is in flight).
pub fn declare_publisher(
    session: &zenoh::Session,
    key: impl Into<String>,
) -> zenoh::Result<zenoh::pubsub::Publisher<'static>> {
    use zenoh::Wait;
    session
        .declare_publisher(key.into())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
}

/// The bytes of a whole fixed-size message.
pub fn bytes_of<T: Pod>(message: &T) -> &[u8] {
    bytemuck::bytes_of(message)
}

/// A whole fixed-size message from exactly its bytes.
pub fn from_bytes<T: Pod>(bytes: &[u8]) -> Option<T> {
    (bytes.len() == std::mem::size_of::<T>()).then(|| bytemuck::pod_read_unaligned(bytes))
}

/// A message with a header and a trailing array of items, of which the
/// first `count` are valid: it crosses the network cut after its last valid
/// item.
pub trait Batch: Pod {
    type Item: Pod;
    /// Bytes before the item array.
    const HEADER: usize;
    /// Valid items, as the message states it.
    fn count(&self) -> usize;
}

impl Batch for WorkMessage {
    type Item = WorkItem;
    const HEADER: usize = std::mem::offset_of!(WorkMessage, items);
    fn count(&self) -> usize {
        self.count as usize
    }
}

impl Batch for ResultMessage {
    type Item = ResultItem;
    const HEADER: usize = std::mem::offset_of!(ResultMessage, items);
    fn count(&self) -> usize {
        self.count as usize
    }
}

/// The bytes of `message` up to its last valid item.
pub fn batch_bytes<T: Batch>(message: &T) -> &[u8] {
    let n = message.count().min(MAX_BATCH_ITEMS);
    &bytemuck::bytes_of(message)[..T::HEADER + n * std::mem::size_of::<T::Item>()]
}

/// The message whose bytes up to its last valid item these are: exactly
/// that length for the count it states, else `None` (a peer's bytes are
/// never trusted).
pub fn batch_from_bytes<T: Batch>(bytes: &[u8]) -> Option<T> {
    if bytes.len() < T::HEADER || bytes.len() > std::mem::size_of::<T>() {
        return None;
    }
    let mut message = T::zeroed();
    bytemuck::bytes_of_mut(&mut message)[..bytes.len()].copy_from_slice(bytes);
    let n = message.count();
    (n <= MAX_BATCH_ITEMS && bytes.len() == T::HEADER + n * std::mem::size_of::<T::Item>()).then_some(message)
}

pub fn hello_from_bytes(bytes: &[u8]) -> Option<WorkerHello> {
    from_bytes(bytes)
}

pub fn control_from_bytes(bytes: &[u8]) -> Option<PoolControl> {
    from_bytes(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse_and_say_what_is_wrong() {
        let e = Endpoint::parse("tcp/10.0.0.1:7447", "--listen").unwrap();
        assert_eq!((e.to_string().as_str(), e.is_loopback()), ("tcp/10.0.0.1:7447", false));
        assert!(Endpoint::parse("tcp/127.0.0.1:9000", "--listen").unwrap().is_loopback());
        assert!(Endpoint::parse("tcp/localhost:9000", "--listen").unwrap().is_loopback());
        let v6 = Endpoint::parse("tcp/[::1]:7447", "--listen").unwrap();
        assert!(v6.is_loopback());
        assert_eq!(v6.to_string(), "tcp/[::1]:7447");
        assert!(!Endpoint::parse("tcp/0.0.0.0:7447", "--listen").unwrap().is_loopback());
        for (text, why) in [
            ("udp/10.0.0.1:7447", "only tcp/"),
            ("tcp/10.0.0.1", "no port"),
            ("tcp/10.0.0.1:99999", "the port"),
            ("tcp/[zz]:1", "IPv6"),
            ("tcp/a b:1", "host name"),
            ("tcp/::1:7447", "host name"),
        ] {
            let message = Endpoint::parse(text, "--connect").unwrap_err().to_string();
            assert!(
                message.contains(why) && message.contains("--connect"),
                "{text}: {message}"
            );
        }
    }

    #[test]
    fn credentials_are_one_user_password_line_and_the_password_is_never_shown() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("c");
        std::fs::write(&file, "alice:s3cret\n").unwrap();
        let c = Credentials::load(&file, "--credentials").unwrap();
        assert_eq!(c.user, "alice");
        assert!(!format!("{c:?}").contains("s3cret"));
        for (text, why) in [
            ("", "0 non-empty lines"),
            ("a:b\nc:d\n", "2 non-empty lines"),
            ("alice\n", "no ':'"),
            (":pw\n", "empty"),
            ("alice :pw\n", "white space"),
        ] {
            std::fs::write(&file, text).unwrap();
            let message = Credentials::load(&file, "--credentials").unwrap_err().to_string();
            assert!(
                message.contains(why) && message.contains("--credentials"),
                "{text:?}: {message}"
            );
            assert!(!message.contains("pw"), "{message}");
        }
        drop(dir);
        assert!(Credentials::load(&file, "--credentials")
            .unwrap_err()
            .to_string()
            .contains("cannot read"));
    }

    #[test]
    fn a_message_on_the_network_is_its_shared_memory_bytes_up_to_the_last_item() {
        let mut work = WorkMessage {
            run_id: 7,
            seed: 9,
            problem_digest: 5,
            count: 3,
            _reserved: 0,
            items: [WorkItem::EMPTY; MAX_BATCH_ITEMS],
        };
        for (i, item) in work.items.iter_mut().take(3).enumerate() {
            item.item_id = 100 + i as u64;
            *item = WorkItem::new(&[0.3, 0.2 + i as f64, 1.5, 0.75], 0, 0, 0xff);
            item.item_id = 100 + i as u64;
        }
        let bytes = batch_bytes(&work);
        assert_eq!(
            bytes.len(),
            <WorkMessage as Batch>::HEADER + 3 * std::mem::size_of::<WorkItem>()
        );
        // The same bytes as the record in memory.
        assert_eq!(bytes, &bytemuck::bytes_of(&work)[..bytes.len()]);
        assert_eq!(batch_from_bytes::<WorkMessage>(bytes), Some(work));
        // A count that does not match the length, a truncated or an overlong
        // message are refused.
        assert_eq!(batch_from_bytes::<WorkMessage>(&bytes[..bytes.len() - 1]), None);
        let mut lying = work;
        lying.count = 4;
        assert_eq!(
            batch_from_bytes::<WorkMessage>(&bytemuck::bytes_of(&lying)[..bytes.len()]),
            None
        );
        lying.count = 1000;
        assert_eq!(batch_from_bytes::<WorkMessage>(bytemuck::bytes_of(&lying)), None);
        assert_eq!(batch_from_bytes::<WorkMessage>(&[0u8; 4]), None);

        let mut results = ResultMessage {
            run_id: 7,
            worker_id: 5,
            count: 1,
            _reserved: 0,
            compute_ns: 1234,
            items: [ResultItem::EMPTY; MAX_BATCH_ITEMS],
        };
        results.items[0].errors_m[3] = 1.25e-4;
        let bytes = batch_bytes(&results);
        assert_eq!(
            bytes.len(),
            <ResultMessage as Batch>::HEADER + std::mem::size_of::<ResultItem>()
        );
        assert_eq!(batch_from_bytes::<ResultMessage>(bytes), Some(results));

        let hello = WorkerHello {
            protocol_version: 1,
            kind: 1,
            worker_id: 42,
            pid: 3,
            cores: 8,
            detail: 0,
        };
        assert_eq!(hello_from_bytes(bytes_of(&hello)), Some(hello));
        assert_eq!(hello_from_bytes(&bytes_of(&hello)[1..]), None);
    }

    #[test]
    fn keys_name_their_worker() {
        assert_eq!(keys::worker_of(&keys::results(0xabc)), Some(0xabc));
        assert_eq!(keys::worker_of(&keys::worker(u64::MAX)), Some(u64::MAX));
        assert_eq!(keys::worker_of("robopt/worker/xyz"), None);
    }
}
