//! Workers on another host, through zenoh: two network namespaces joined by
//! a veth pair stand for two hosts (addresses exist only inside them).
//! `robopt` runs in one, `robopt-worker --connect` in the other; the run
//! must give the numbers of `--workers 0`, also when a remote worker is
//! killed mid-run, and a worker with wrong credentials must be refused.
//! Where namespaces cannot be made (not root, no `ip`), the same test runs
//! over loopback and says so.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use robopt_tests::{assert_gone, heavy_problem, read_result, result_numbers, run_args, scratch, wait_until, Proc};
use serde_json::Value;

const RUN_TIMEOUT: Duration = Duration::from_secs(90);
const GENERATIONS: &str = "400";

/// Two hosts: the coordinator's and the workers'.
struct Hosts {
    /// (coordinator namespace, worker namespace), or loopback.
    netns: Option<(String, String)>,
    coordinator_ip: String,
    /// The coordinator's end of the link (its veth, or lo).
    coordinator_link: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let output = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if output.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&output.stderr).trim()
        ))
    }
}

impl Hosts {
    /// Two hosts for the test `tag` (0, 1, …: tests of this file run at once).
    fn make(tag: u32) -> Hosts {
        let pid = std::process::id();
        let (c, w) = (format!("rbpc{pid}{tag}"), format!("rbpw{pid}{tag}"));
        // A /24 of 10/8 picked from the pid and the tag, used only inside the pair.
        let net = format!("10.{}.{}", 100 + (pid + 37 * tag) % 100, (pid / 100) % 250);
        let (vc, vw) = (format!("rbvc{pid}{tag}"), format!("rbvw{pid}{tag}"));
        let hosts = Hosts {
            netns: Some((c.clone(), w.clone())),
            coordinator_ip: format!("{net}.1"),
            coordinator_link: vc.clone(),
        };
        let setup = || -> Result<(), String> {
            ip(&["netns", "add", &c])?;
            ip(&["netns", "add", &w])?;
            ip(&["link", "add", &vc, "type", "veth", "peer", "name", &vw])?;
            ip(&["link", "set", &vc, "netns", &c])?;
            ip(&["link", "set", &vw, "netns", &w])?;
            for (ns, dev, host) in [(&c, &vc, 1), (&w, &vw, 2)] {
                ip(&["-n", ns, "addr", "add", &format!("{net}.{host}/24"), "dev", dev])?;
                ip(&["-n", ns, "link", "set", dev, "up"])?;
                ip(&["-n", ns, "link", "set", "lo", "up"])?;
            }
            Ok(())
        };
        match setup() {
            Ok(()) => {
                eprintln!("two hosts: netns {c} ({net}.1) and {w} ({net}.2), joined by a veth pair");
                hosts
            }
            Err(why) => {
                drop(hosts); // removes what was made
                eprintln!("network namespaces cannot be made here ({why}): running over loopback instead");
                Hosts {
                    netns: None,
                    coordinator_ip: "127.0.0.1".to_string(),
                    coordinator_link: "lo".to_string(),
                }
            }
        }
    }

    fn coordinator_ns(&self) -> Option<&str> {
        self.netns.as_ref().map(|(c, _)| c.as_str())
    }

    fn worker_ns(&self) -> Option<&str> {
        self.netns.as_ref().map(|(_, w)| w.as_str())
    }

    fn endpoint(&self, port: u16) -> String {
        format!("tcp/{}:{port}", self.coordinator_ip)
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some((c, w)) = &self.netns {
            // Deleting a namespace deletes its end of the pair, and so both.
            let _ = ip(&["netns", "del", c]);
            let _ = ip(&["netns", "del", w]);
        }
    }
}

fn log_says(path: &Path, needle: &str) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| t.contains(needle))
}

/// No process of `endpoint` and no file of the run's pool is left.
#[track_caller]
fn assert_nothing_left(result: &Value, endpoint: &str) {
    assert_gone(endpoint, result["pool"]["pool"].as_str().unwrap_or_default());
}

#[test]
fn remote_workers_give_the_numbers_of_an_in_process_run_and_wrong_credentials_are_refused() {
    let dir = scratch("remote");
    let problem = heavy_problem(&dir);
    let credentials = dir.join("credentials");
    std::fs::write(&credentials, "robopt:correct-horse\n").unwrap();
    let wrong = dir.join("wrong");
    std::fs::write(&wrong, "robopt:battery-staple\n").unwrap();
    let (credentials, wrong) = (
        credentials.to_string_lossy().into_owned(),
        wrong.to_string_lossy().into_owned(),
    );
    let out = |name: &str| -> PathBuf { dir.join(name) };

    // The reference: every cost in the coordinator's own process.
    let reference_dir = out("reference");
    let mut args = run_args(&problem, GENERATIONS, "5", reference_dir.to_str().unwrap());
    args.extend(["--workers", "0"]);
    let (code, _, stderr) = Proc::start("robopt", &args).finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let reference = read_result(&reference_dir);

    let hosts = Hosts::make(0);
    let port = 20_000 + (std::process::id() % 20_000) as u16;

    // 1. One remote worker does all the work.
    let endpoint = hosts.endpoint(port);
    let remote_dir = out("remote");
    let mut args = run_args(&problem, GENERATIONS, "5", remote_dir.to_str().unwrap());
    args.extend(["--workers", "0", "--listen", &endpoint, "--credentials", &credentials]);
    let coordinator = Proc::start_in(hosts.coordinator_ns(), "robopt", &args, None);
    let worker = Proc::start_in(
        hosts.worker_ns(),
        "robopt-worker",
        &[
            "--connect",
            &endpoint,
            "--once",
            "--credentials",
            &credentials,
            "--threads",
            "2",
        ],
        None,
    );
    let (code, _, stderr) = coordinator.finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, _, worker_err) = worker.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "the worker leaves when told: {worker_err}");
    let remote = read_result(&remote_dir);
    assert_eq!(
        result_numbers(&remote),
        result_numbers(&reference),
        "remote worker against --workers 0"
    );
    let pool = &remote["pool"];
    assert_eq!(pool["remote"]["authenticated"], true);
    assert_eq!(pool["remote"]["worker_goodbyes"], 1, "{pool}");
    // Exactly once: what the remote worker says it costed is what was sent,
    // and a single worker has no one to hedge with.
    assert_eq!(pool["remote"]["items_costed_by_workers"], pool["items_sent"], "{pool}");
    assert_eq!(pool["results_used"], pool["items_sent"], "{pool}");
    assert_eq!(pool["hedged_items"], 0, "{pool}");
    assert_eq!(pool["jobs_costed_in_process"], 0, "{pool}");
    assert_nothing_left(&remote, &endpoint);

    // 2. One local and two remote workers; one remote worker is killed
    // mid-run. Its items go to the others.
    let endpoint = hosts.endpoint(port + 1);
    let killed_dir = out("killed");
    let mut args = run_args(&problem, GENERATIONS, "5", killed_dir.to_str().unwrap());
    args.extend([
        "--workers",
        "1",
        "--listen",
        &endpoint,
        "--credentials",
        &credentials,
        "--remote-workers",
        "2",
    ]);
    let coordinator = Proc::start_in(hosts.coordinator_ns(), "robopt", &args, None);
    let worker_args = [
        "--connect",
        endpoint.as_str(),
        "--once",
        "--credentials",
        credentials.as_str(),
        "--threads",
        "1",
        "--verbose",
    ];
    let victim_log = dir.join("victim.log");
    let victim = Proc::start_in(hosts.worker_ns(), "robopt-worker", &worker_args, Some(&victim_log));
    let survivor = Proc::start_in(hosts.worker_ns(), "robopt-worker", &worker_args, None);
    assert!(
        wait_until(Duration::from_secs(20), || log_says(&victim_log, "joined")),
        "the victim never joined: {:?}",
        std::fs::read_to_string(&victim_log)
    );
    std::thread::sleep(Duration::from_millis(400));
    victim.signal(libc::SIGKILL);
    let _ = victim.finish(Duration::from_secs(5));
    let (code, _, stderr) = coordinator.finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, _, survivor_err) = survivor.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{survivor_err}");
    let killed = read_result(&killed_dir);
    assert_eq!(
        result_numbers(&killed),
        result_numbers(&reference),
        "a remote worker killed mid-run"
    );
    let pool = &killed["pool"];
    assert!(
        pool["worker_failures"].as_u64() >= Some(1),
        "the death was seen: {pool}"
    );
    assert!(pool["results_used"].as_u64() > Some(0), "{pool}");
    assert_nothing_left(&killed, &endpoint);

    // 3. Wrong or missing credentials are refused with a clear message;
    // the right ones are admitted and finish the run.
    let endpoint = hosts.endpoint(port + 2);
    let guarded_dir = out("guarded");
    let mut args = run_args(&problem, GENERATIONS, "5", guarded_dir.to_str().unwrap());
    args.extend(["--workers", "0", "--listen", &endpoint, "--credentials", &credentials]);
    let coordinator = Proc::start_in(hosts.coordinator_ns(), "robopt", &args, None);
    let with_wrong = ["--connect", endpoint.as_str(), "--credentials", wrong.as_str()];
    let (code, _, refused) =
        Proc::start_in(hosts.worker_ns(), "robopt-worker", &with_wrong, None).finish(Duration::from_secs(30));
    assert_eq!(code, Some(2), "{refused}");
    assert!(
        refused.contains("refused") && refused.contains("wrong user or password") && !refused.contains("battery"),
        "{refused}"
    );
    let (code, _, refused) = Proc::start_in(hosts.worker_ns(), "robopt-worker", &["--connect", &endpoint], None)
        .finish(Duration::from_secs(30));
    assert_eq!(code, Some(2), "{refused}");
    assert!(
        refused.contains("refused") && refused.contains("--credentials"),
        "{refused}"
    );
    let admitted = Proc::start_in(
        hosts.worker_ns(),
        "robopt-worker",
        &["--connect", &endpoint, "--once", "--credentials", &credentials],
        None,
    );
    let (code, _, stderr) = coordinator.finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let _ = admitted.finish(Duration::from_secs(10));
    let guarded = read_result(&guarded_dir);
    assert_eq!(result_numbers(&guarded), result_numbers(&reference));
    assert_eq!(guarded["pool"]["workers_joined"], 1, "only the admitted worker joined");
    assert_nothing_left(&guarded, &endpoint);

    drop(hosts);
}

/// Whether `haystack` holds `needle` anywhere.
fn contains_bytes(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}

/// A packet capture of the coordinator's link for as long as it lives
/// (tcpdump in the coordinator's namespace), if tcpdump is here.
struct Capture {
    tcpdump: Option<std::process::Child>,
    file: PathBuf,
}

impl Capture {
    fn start(hosts: &Hosts, file: PathBuf, port: u16) -> Capture {
        let mut command = match hosts.coordinator_ns() {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns, "tcpdump"]);
                c
            }
            None => Command::new("tcpdump"),
        };
        command
            // -Z root: tcpdump keeps the rights to write into the test's
            // folder (root's alone) rather than dropping to its own user.
            .args([
                "-Z",
                "root",
                "-i",
                &hosts.coordinator_link,
                "--immediate-mode",
                "-U",
                "-s",
                "0",
                "-w",
            ])
            .arg(&file)
            .args(["tcp", "port", &port.to_string()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        let tcpdump = match command.spawn() {
            Ok(mut child) => {
                // tcpdump says "listening on …" once it captures.
                let ready = wait_until(Duration::from_secs(10), || file.exists());
                if !ready {
                    let _ = child.kill();
                    let _ = child.wait();
                    eprintln!("tcpdump did not start: the capture checks are skipped");
                    None
                } else {
                    std::thread::sleep(Duration::from_millis(300));
                    Some(child)
                }
            }
            Err(e) => {
                eprintln!("no tcpdump here ({e}): the capture checks are skipped (.ci/run installs it)");
                None
            }
        };
        Capture { tcpdump, file }
    }

    /// Stops the capture; its bytes, if there was one.
    fn finish(mut self) -> Option<Vec<u8>> {
        let mut child = self.tcpdump.take()?;
        // Immediate mode hands every packet over as it comes; a moment for
        // the last ones to be written.
        std::thread::sleep(Duration::from_millis(500));
        // SAFETY: kill only signals the capture we started.
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let _ = child.wait();
        std::fs::read(&self.file).ok()
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        if let Some(mut child) = self.tcpdump.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The little-endian bytes of each value of a result's best design: a work
/// item the coordinator sent carried them.
fn design_bytes(result: &Value) -> Vec<[u8; 8]> {
    result["best_design"]
        .as_object()
        .expect("best_design")
        .values()
        .map(|v| v.as_f64().expect("a number").to_le_bytes())
        .collect()
}

/// A certificate signed by the CA in `ca` that expired yesterday.
fn expired_certificate(ca: &Path, into: &Path) {
    use rcgen::{CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, Issuer, KeyPair};
    let ca_key = KeyPair::from_pem(&std::fs::read_to_string(ca.join("ca-key.pem")).unwrap()).unwrap();
    let issuer = Issuer::from_ca_cert_pem(&std::fs::read_to_string(ca.join("ca.pem")).unwrap(), ca_key).unwrap();
    let mut params = CertificateParams::default();
    let mut name = DistinguishedName::new();
    name.push(DnType::CommonName, "expired-worker");
    params.distinguished_name = name;
    params.extended_key_usages = vec![ExtendedKeyUsagePurpose::ClientAuth];
    let now = time::OffsetDateTime::now_utc();
    params.not_before = now - time::Duration::days(30);
    params.not_after = now - time::Duration::days(1);
    let key = KeyPair::generate().unwrap();
    let certificate = params.signed_by(&key, &issuer).unwrap();
    std::fs::create_dir_all(into).unwrap();
    std::fs::copy(ca.join("ca.pem"), into.join("ca.pem")).unwrap();
    std::fs::write(into.join("cert.pem"), certificate.pem()).unwrap();
    let key_path = into.join("key.pem");
    std::fs::write(&key_path, key.serialize_pem()).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&key_path, std::fs::Permissions::from_mode(0o600)).unwrap();
}

fn robopt_ok(args: &[&str]) -> String {
    let (code, stdout, stderr) = Proc::start("robopt", args).finish(Duration::from_secs(30));
    assert_eq!(code, Some(0), "robopt {}: {stderr}", args.join(" "));
    stdout
}

#[test]
fn tls_workers_give_the_same_numbers_over_an_encrypted_link_and_strangers_are_refused() {
    let dir = scratch("tls");
    let problem = heavy_problem(&dir);
    let hosts = Hosts::make(1);
    let port = 20_000 + (std::process::id() % 20_000) as u16 + 10;
    let path = |name: &str| dir.join(name).to_string_lossy().into_owned();

    // The reference: every cost in the coordinator's own process.
    let reference_dir = path("reference");
    let mut args = run_args(&problem, "30", "5", &reference_dir);
    args.extend(["--workers", "0"]);
    let (code, _, stderr) = Proc::start("robopt", &args).finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let reference = read_result(Path::new(&reference_dir));

    // The run's CA and its certificates; a stranger's CA.
    let (ca, other) = (path("ca"), path("other-ca"));
    let said = robopt_ok(&["certs", "init", &ca]);
    assert!(said.contains("ca-key.pem") && said.contains("0600"), "{said}");
    robopt_ok(&[
        "certs",
        "issue",
        &ca,
        "--name",
        "coordinator",
        "--host",
        &hosts.coordinator_ip,
    ]);
    robopt_ok(&["certs", "issue", &ca, "--name", "worker"]);
    robopt_ok(&["certs", "init", &other]);
    robopt_ok(&["certs", "issue", &other, "--name", "worker"]);
    use std::os::unix::fs::PermissionsExt;
    for key in [
        dir.join("ca/ca-key.pem"),
        dir.join("ca/worker/key.pem"),
        dir.join("ca/coordinator/key.pem"),
    ] {
        let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{}", key.display());
    }
    expired_certificate(&dir.join("ca"), &dir.join("expired"));
    let bare = dir.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(dir.join("ca/ca.pem"), bare.join("ca.pem")).unwrap();
    let (coordinator_tls, worker_tls) = (path("ca/coordinator"), path("ca/worker"));

    // 1. A TCP run first, captured: the capture holds the designs sent, so
    // the same check on the TLS run below can fail.
    let tcp_endpoint = hosts.endpoint(port);
    let tcp_dir = path("tcp");
    let mut args = run_args(&problem, "30", "5", &tcp_dir);
    args.extend(["--workers", "0", "--listen", &tcp_endpoint, "--insecure"]);
    let capture = Capture::start(&hosts, dir.join("tcp.pcap"), port);
    let coordinator = Proc::start_in(hosts.coordinator_ns(), "robopt", &args, None);
    let worker = Proc::start_in(
        hosts.worker_ns(),
        "robopt-worker",
        &["--connect", &tcp_endpoint, "--once"],
        None,
    );
    let (code, _, stderr) = coordinator.finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let _ = worker.finish(Duration::from_secs(10));
    let tcp = read_result(Path::new(&tcp_dir));
    assert_eq!(result_numbers(&tcp), result_numbers(&reference));
    let tcp_capture = capture.finish();
    if let Some(bytes) = &tcp_capture {
        let found: Vec<bool> = design_bytes(&tcp).iter().map(|d| contains_bytes(bytes, d)).collect();
        assert!(
            found.iter().all(|&f| f),
            "a plain TCP run shows its designs on the wire ({} bytes captured; best design's values found: {found:?}; {}; pool {})",
            bytes.len(),
            tcp["best_design"],
            tcp["pool"]
        );
    }

    // 2. The TLS run, captured. Before the run's worker, strangers try:
    // another CA's certificate, an expired one, none, and plain TCP.
    let endpoint = format!("tls/{}:{}", hosts.coordinator_ip, port + 1);
    let tls_dir = path("tls-run");
    let mut args = run_args(&problem, "30", "5", &tls_dir);
    args.extend(["--workers", "0", "--listen", &endpoint, "--tls", &coordinator_tls]);
    let capture = Capture::start(&hosts, dir.join("tls.pcap"), port + 1);
    let coordinator_log = dir.join("coordinator.log");
    let coordinator = Proc::start_in(hosts.coordinator_ns(), "robopt", &args, Some(&coordinator_log));
    assert!(
        wait_until(Duration::from_secs(20), || log_says(
            &coordinator_log,
            "accepting remote workers"
        )),
        "the coordinator never listened: {:?}",
        std::fs::read_to_string(&coordinator_log)
    );
    let other_worker = path("other-ca/worker");
    let expired = path("expired");
    let bare = bare.to_string_lossy().into_owned();
    let plain = format!("tcp/{}:{}", hosts.coordinator_ip, port + 1);
    let strangers: [(&str, Vec<&str>); 4] = [
        (
            "another CA's certificate",
            vec!["--connect", &endpoint, "--tls", &other_worker],
        ),
        (
            "an expired certificate",
            vec!["--connect", &endpoint, "--tls", &expired],
        ),
        ("no certificate", vec!["--connect", &endpoint, "--tls", &bare]),
        ("plain TCP", vec!["--connect", &plain, "--join-timeout-s", "20"]),
    ];
    for (who, worker_args) in &strangers {
        let (code, _, stderr) =
            Proc::start_in(hosts.worker_ns(), "robopt-worker", worker_args, None).finish(Duration::from_secs(40));
        assert_eq!(code, Some(2), "{who}: {stderr}");
        assert!(stderr.contains("refused"), "{who}: {stderr}");
        if *who != "plain TCP" {
            assert!(
                stderr.contains("TLS connection") && stderr.contains(&endpoint),
                "{who}: {stderr}"
            );
        }
        // The worker's reason, as rustls gives it (two CAs never share a
        // name, so a stranger's CA is an unknown issuer, not a bad signature).
        let reason = match *who {
            "another CA's certificate" => "UnknownIssuer",
            "no certificate" => "CertificateRequired",
            "an expired certificate" => "CertificateExpired",
            _ => "",
        };
        assert!(stderr.contains(reason), "{who}: {reason} in {stderr}");
        eprintln!("{who}: {}", stderr.trim());
    }
    let worker = Proc::start_in(
        hosts.worker_ns(),
        "robopt-worker",
        &["--connect", &endpoint, "--tls", &worker_tls, "--once"],
        None,
    );
    let (code, _, _) = coordinator.finish(RUN_TIMEOUT);
    let coordinator_err = std::fs::read_to_string(&coordinator_log).unwrap_or_default();
    assert_eq!(code, Some(0), "{coordinator_err}");
    let (code, _, worker_err) = worker.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{worker_err}");
    let tls = read_result(Path::new(&tls_dir));
    assert_eq!(
        result_numbers(&tls),
        result_numbers(&reference),
        "TLS against --workers 0"
    );
    let remote = &tls["pool"]["remote"];
    assert_eq!(remote["tls"], true, "{remote}");
    assert_eq!(tls["pool"]["workers_joined"], 1, "only the run's worker joined");
    // Each stranger was refused by the coordinator too, and it said so.
    // One refusal each; the plain TCP worker's port probe is one more.
    assert_eq!(remote["tls_refusals"], 5, "{remote}");
    assert!(
        coordinator_err.matches("refused a worker's TLS connection").count() >= 4,
        "{coordinator_err}"
    );
    if let Some(bytes) = capture.finish() {
        assert!(bytes.len() > 10_000, "the TLS run was captured: {} bytes", bytes.len());
        for design in design_bytes(&tls) {
            assert!(
                !contains_bytes(&bytes, &design),
                "a design's bytes crossed the TLS link in the clear"
            );
        }
        assert!(
            !contains_bytes(&bytes, b"robopt/"),
            "zenoh's key expressions crossed in the clear"
        );
    }
    assert_nothing_left(&tls, &endpoint);

    // 3. The door stays shut without TLS or credentials off loopback, and
    // TLS files that are not what they should be are refused by name.
    let refused = |args: &[&str], needle: &str| {
        let (code, _, stderr) = Proc::start("robopt", args).finish(Duration::from_secs(30));
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains(needle), "{needle:?} in {stderr}");
    };
    let out = path("refused");
    let mut args = run_args(&problem, "3", "5", &out);
    args.extend(["--workers", "0", "--listen", "tcp/0.0.0.0:7447"]);
    refused(&args, "without --tls or --credentials");
    let mut args = run_args(&problem, "3", "5", &out);
    args.extend(["--workers", "0", "--listen", "tls/127.0.0.1:7447"]);
    refused(&args, "a tls/ endpoint needs --tls DIR");
    let mut args = run_args(&problem, "3", "5", &out);
    args.extend(["--workers", "0", "--listen", "tls/127.0.0.1:7447", "--tls", &bare]);
    refused(&args, "cert.pem: missing");
    std::fs::set_permissions(
        dir.join("ca/coordinator/key.pem"),
        std::fs::Permissions::from_mode(0o644),
    )
    .unwrap();
    let mut args = run_args(&problem, "3", "5", &out);
    args.extend([
        "--workers",
        "0",
        "--listen",
        "tls/127.0.0.1:7447",
        "--tls",
        &coordinator_tls,
    ]);
    refused(&args, "readable by others (mode 644)");
    assert!(!Path::new(&out).exists(), "nothing written on refusal");
    drop(hosts);
}
