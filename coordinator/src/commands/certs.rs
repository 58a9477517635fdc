//! `robopt certs`: a certificate authority of the user's own for TLS
//! between a coordinator and its remote workers, and certificates it signs.
//!
//! `init DIR` writes the CA: `ca.pem` (its certificate, public) and
//! `ca-key.pem` (its key, mode 0600: whoever holds it can admit workers).
//! `issue DIR --name NAME [--host HOST]…` writes `DIR/NAME/`: `ca.pem`,
//! `cert.pem` and `key.pem` (0600), the folder `--tls` takes. A
//! coordinator's certificate names the hosts its workers connect to
//! (`--host`, an address or a name); a worker's needs none. Keys are ECDSA
//! P-256 (rcgen's default), made with ring.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose, SanType,
};
use robopt_protocol::remote::TlsFiles;

use crate::RunError;

#[derive(Debug, Clone, Args)]
pub struct CertsArgs {
    #[command(subcommand)]
    pub action: CertsAction,
}

#[derive(Debug, Clone, Subcommand)]
pub enum CertsAction {
    /// Make a certificate authority in DIR: ca.pem and ca-key.pem (keep the key to yourself).
    Init {
        dir: PathBuf,
        /// Days the CA is valid.
        #[arg(long, default_value_t = 3650)]
        days: u32,
        /// Replace a CA already in DIR (issue the certificates again: the folders of the old
        /// one keep trusting it until they are replaced).
        #[arg(long)]
        force: bool,
    },
    /// Issue a certificate signed by DIR's CA into DIR/NAME (ca.pem, cert.pem, key.pem): give
    /// the folder to --tls on that side. With --host it is a coordinator's (a TLS server's),
    /// without one a worker's (a client's): neither can act as the other.
    Issue {
        dir: PathBuf,
        /// Who it is for (letters, digits, '.', '-', '_'): the folder's name and the certificate's.
        #[arg(long)]
        name: String,
        /// A host name or address the holder is reached at: a coordinator's certificate needs
        /// the one its workers --connect to (repeat for more).
        #[arg(long, value_name = "HOST")]
        host: Vec<String>,
        /// Days the certificate is valid.
        #[arg(long, default_value_t = 365)]
        days: u32,
        /// Replace a certificate already issued under NAME.
        #[arg(long)]
        force: bool,
    },
}

const CA_KEY: &str = "ca-key.pem";

/// `robopt certs`.
pub fn certs(args: &CertsArgs) -> Result<String, RunError> {
    match &args.action {
        CertsAction::Init { dir, days, force } => init(dir, *days, *force),
        CertsAction::Issue {
            dir,
            name,
            host,
            days,
            force,
        } => issue(dir, name, host, *days, *force),
    }
}

fn failed(what: String) -> impl FnOnce(rcgen::Error) -> RunError {
    move |e| RunError::failed(format!("{what}: {e}"))
}

/// From now to `days` days on.
fn validity(params: &mut CertificateParams, days: u32, flag: &str) -> Result<(), RunError> {
    if days == 0 || days > 36_500 {
        return Err(RunError::bad_input(format!(
            "{flag} {days}: must be from 1 to 36500 days"
        )));
    }
    let now = time::OffsetDateTime::now_utc();
    // An hour of slack for clocks that disagree a little.
    params.not_before = now - time::Duration::hours(1);
    params.not_after = now + time::Duration::days(i64::from(days));
    Ok(())
}

/// Writes `contents` to a new file (`private`: mode 0600 from its creation).
fn write_new(path: &Path, contents: &str, private: bool) -> Result<(), RunError> {
    use std::io::Write as _;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(if private { 0o600 } else { 0o644 });
    }
    let mut file = options
        .open(path)
        .map_err(RunError::io(format!("cannot write {}", path.display())))?;
    #[cfg(unix)]
    if private {
        // An older file keeps its mode through open: set it.
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(RunError::io(format!("cannot make {} private", path.display())))?;
    }
    file.write_all(contents.as_bytes())
        .and_then(|()| file.sync_all())
        .map_err(RunError::io(format!("cannot write {}", path.display())))
}

fn init(dir: &Path, days: u32, force: bool) -> Result<String, RunError> {
    let key_path = dir.join(CA_KEY);
    if key_path.exists() && !force {
        return Err(RunError::bad_input(format!(
            "certs init {}: it already holds a CA ({}); pass --force to replace it (then issue every certificate again: a folder issued by the old CA trusts only the old one)",
            dir.display(),
            key_path.display()
        )));
    }
    let key = KeyPair::generate().map_err(failed("cannot make the CA's key".into()))?;
    let mut params = CertificateParams::default();
    validity(&mut params, days, "--days")?;
    // Named after its key, so that two CAs never share a name (a
    // certificate of another CA is then an unknown issuer, not a bad
    // signature).
    let id: String = key
        .public_key_raw()
        .iter()
        .rev()
        .take(4)
        .map(|b| format!("{b:02x}"))
        .collect();
    let mut name = DistinguishedName::new();
    name.push(DnType::CommonName, format!("robopt CA {id}"));
    name.push(DnType::OrganizationName, "robopt");
    params.distinguished_name = name;
    params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    params.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let certificate = params
        .self_signed(&key)
        .map_err(failed("cannot make the CA's certificate".into()))?;
    std::fs::create_dir_all(dir).map_err(RunError::io(format!("cannot create {}", dir.display())))?;
    write_new(&key_path, &key.serialize_pem(), true)?;
    write_new(&dir.join(TlsFiles::CA), &certificate.pem(), false)?;
    let mut out = String::new();
    let _ = writeln!(out, "wrote {} (the CA's certificate)", dir.join(TlsFiles::CA).display());
    let _ = writeln!(
        out,
        "wrote {} (its key, mode 0600: whoever holds it can admit workers)",
        key_path.display()
    );
    let _ = writeln!(
        out,
        "next: robopt certs issue {} --name coordinator --host ADDRESS, and --name worker-1 … for each worker",
        dir.display()
    );
    Ok(out)
}

fn issue(dir: &Path, name: &str, hosts: &[String], days: u32, force: bool) -> Result<String, RunError> {
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_'))
        || name.starts_with('.')
    {
        return Err(RunError::bad_input(format!(
            "--name {name:?}: letters, digits, '.', '-' and '_' only (at most 64, not starting with '.')"
        )));
    }
    let ca_path = dir.join(TlsFiles::CA);
    let key_path = dir.join(CA_KEY);
    let read = |path: &Path| {
        std::fs::read_to_string(path).map_err(|e| {
            RunError::bad_input(format!(
                "certs issue {}: cannot read {} ({e}); make a CA first with robopt certs init {}",
                dir.display(),
                path.display(),
                dir.display()
            ))
        })
    };
    let (ca_pem, ca_key_pem) = (read(&ca_path)?, read(&key_path)?);
    let ca_key = KeyPair::from_pem(&ca_key_pem)
        .map_err(|e| RunError::bad_input(format!("{}: not a private key: {e}", key_path.display())))?;
    let issuer = Issuer::from_ca_cert_pem(&ca_pem, ca_key)
        .map_err(|e| RunError::bad_input(format!("{}: not a CA certificate: {e}", ca_path.display())))?;
    let out_dir = dir.join(name);
    if out_dir.join(TlsFiles::KEY).exists() && !force {
        return Err(RunError::bad_input(format!(
            "--name {name}: {} already holds a certificate; pass --force to replace it",
            out_dir.display()
        )));
    }
    let mut params = CertificateParams::default();
    validity(&mut params, days, "--days")?;
    let mut subject = DistinguishedName::new();
    subject.push(DnType::CommonName, name);
    subject.push(DnType::OrganizationName, "robopt");
    params.distinguished_name = subject;
    for host in hosts {
        let san = match host.parse::<std::net::IpAddr>() {
            Ok(ip) => SanType::IpAddress(ip),
            Err(_)
                if host.is_empty()
                    || host.len() > 253
                    || !host
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-')) =>
            {
                return Err(RunError::bad_input(format!(
                    "--host {host:?}: not a host name or address"
                )))
            }
            Err(_) => {
                let dns = host
                    .clone()
                    .try_into()
                    .map_err(|_| RunError::bad_input(format!("--host {host:?}: not a host name or address")))?;
                SanType::DnsName(dns)
            }
        };
        params.subject_alt_names.push(san);
    }
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    // A coordinator's certificate (named hosts) serves, a worker's is a
    // client's: a worker cannot pose as the coordinator, nor the reverse.
    params.extended_key_usages = vec![if hosts.is_empty() {
        ExtendedKeyUsagePurpose::ClientAuth
    } else {
        ExtendedKeyUsagePurpose::ServerAuth
    }];
    let key = KeyPair::generate().map_err(failed(format!("cannot make {name}'s key")))?;
    let certificate = params
        .signed_by(&key, &issuer)
        .map_err(failed(format!("cannot sign {name}'s certificate")))?;
    std::fs::create_dir_all(&out_dir).map_err(RunError::io(format!("cannot create {}", out_dir.display())))?;
    write_new(&out_dir.join(TlsFiles::KEY), &key.serialize_pem(), true)?;
    write_new(&out_dir.join(TlsFiles::CERTIFICATE), &certificate.pem(), false)?;
    write_new(&out_dir.join(TlsFiles::CA), &ca_pem, false)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "wrote {} (ca.pem, cert.pem, key.pem mode 0600): {name}, valid {days} days, {}",
        out_dir.display(),
        if hosts.is_empty() {
            "a worker's (TLS client)".to_string()
        } else {
            format!("a coordinator's (TLS server) for {}", hosts.join(", "))
        }
    );
    let _ = writeln!(
        out,
        "use it as --tls {} on that side (robopt run --listen tls/HOST:PORT, or robopt-worker --connect tls/HOST:PORT)",
        out_dir.display()
    );
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ca_issues_folders_that_tls_takes_and_refuses_what_it_should() {
        let dir = tempfile::tempdir().unwrap();
        let ca = dir.path().join("ca");
        let e = issue(&ca, "w", &[], 30, false).unwrap_err().to_string();
        assert!(e.contains("make a CA first with robopt certs init"), "{e}");
        init(&ca, 10, false).unwrap();
        let e = init(&ca, 10, false).unwrap_err().to_string();
        assert!(e.contains("already holds a CA") && e.contains("--force"), "{e}");
        issue(&ca, "coordinator", &["10.0.0.1".into(), "robopt.lan".into()], 30, false).unwrap();
        let files = TlsFiles::load(&ca.join("coordinator"), "--tls", true).unwrap();
        assert!(files.identity.is_some());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            for key in [ca.join(CA_KEY), ca.join("coordinator").join(TlsFiles::KEY)] {
                assert_eq!(std::fs::metadata(&key).unwrap().permissions().mode() & 0o777, 0o600);
            }
        }
        let e = issue(&ca, "coordinator", &[], 30, false).unwrap_err().to_string();
        assert!(e.contains("already holds a certificate"), "{e}");
        for bad in ["", "../x", ".hidden", "a b"] {
            let e = issue(&ca, bad, &[], 30, false).unwrap_err().to_string();
            assert!(e.contains("--name"), "{bad}: {e}");
        }
        let e = issue(&ca, "w", &["not a host!".into()], 30, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--host \"not a host!\""), "{e}");
        let e = issue(&ca, "w", &[], 0, false).unwrap_err().to_string();
        assert!(e.contains("--days 0"), "{e}");
    }
}
