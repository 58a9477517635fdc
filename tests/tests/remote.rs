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
    fn make() -> Hosts {
        let pid = std::process::id();
        let (c, w) = (format!("rbpc{pid}"), format!("rbpw{pid}"));
        // A /24 of 10/8 picked from the pid, used only inside the pair.
        let net = format!("10.{}.{}", 100 + pid % 100, (pid / 100) % 250);
        let hosts = Hosts {
            netns: Some((c.clone(), w.clone())),
            coordinator_ip: format!("{net}.1"),
        };
        let (vc, vw) = (format!("rbvc{pid}"), format!("rbvw{pid}"));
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

    let hosts = Hosts::make();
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
