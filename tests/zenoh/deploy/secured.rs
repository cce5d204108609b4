//! The secured router of `deploy/zenoh/` on loopback: certificates from its
//! `make-test-certs.sh`, the router opened from its `router.json5` by our embedded-router code,
//! every party with its role's `client.json5`. A deployed trial through it gives the in-process
//! result while a monitor identity's forgeries never reach a node (and a trial host's, which the
//! access control lets through, are counted as unauthenticated: the counters can see them);
//! clients without a valid certificate or password are refused.

use super::*;
use explore::codec::{Header, Seal};
use explore::transport::{TransportError, open_session_listening};

/// `deploy/zenoh/make-test-certs.sh DIR`: certificates and configurations for every role. Needs
/// openssl; without it the test is skipped, except under `CI=true`, where that is a failure.
pub(crate) fn make_certs(name: &str) -> Option<PathBuf> {
    let dir = out_dir(&format!("certs-{name}"));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/deploy/zenoh/make-test-certs.sh");
    let o = match Command::new("bash").arg(script).arg(&dir).output() {
        Ok(o) => o,
        Err(e) => panic!("cannot run bash: {e}"),
    };
    if !o.status.success() {
        let stderr = String::from_utf8_lossy(&o.stderr);
        if stderr.contains("needs openssl") && std::env::var("CI").as_deref() != Ok("true") {
            eprintln!("skipped: {stderr}");
            return None;
        }
        panic!("make-test-certs.sh: {stderr}");
    }
    Some(dir)
}

/// A router opened from `DIR/router.json5` on a loopback TLS port the system picks, in this
/// process (the code of `explore run`'s embedded router), until dropped.
pub(crate) struct TestRouter {
    runtime: tokio::runtime::Runtime,
    session: Option<zenoh::Session>,
    pub endpoint: String,
}

impl TestRouter {
    pub(crate) fn open(certs: &Path) -> Self {
        let runtime = runtime();
        let options = SessionOptions {
            listen: vec!["quic/127.0.0.1:0".into()],
            config_file: Some(certs.join("router.json5")),
            mode: Some("router".into()),
            ..SessionOptions::default()
        };
        let (session, mut bound) = runtime
            .block_on(async {
                tokio::time::timeout(Duration::from_secs(30), open_session_listening(&options)).await
            })
            .expect("the router opens in time")
            .expect("the router opens");
        let endpoint = bound.remove(0);
        Self { runtime, session: Some(session), endpoint }
    }
}

impl Drop for TestRouter {
    fn drop(&mut self) {
        if let Some(s) = self.session.take() {
            self.runtime.block_on(async {
                let _ = tokio::time::timeout(Duration::from_secs(5), s.close()).await;
            });
        }
    }
}

/// `DIR/ROLE.json5` with its endpoint replaced by `endpoint`, written as `DIR/ROLE-at.json5`
/// (for the processes that take no `--connect`).
pub(crate) fn client_config_at(certs: &Path, role: &str, endpoint: &str) -> PathBuf {
    let text = std::fs::read_to_string(certs.join(format!("{role}.json5"))).unwrap();
    assert!(text.contains("quic/localhost:7447"), "the template's endpoint");
    let path = certs.join(format!("{role}-at.json5"));
    std::fs::write(&path, text.replace("quic/localhost:7447", endpoint)).unwrap();
    path
}

/// The forgeries one session sent on one key.
struct Forger {
    publisher: zenoh::pubsub::Publisher<'static>,
    sent: std::collections::HashSet<Vec<u8>>,
    count: u64,
}

impl Forger {
    async fn new(session: &zenoh::Session, key: String) -> Self {
        let publisher = session
            .declare_publisher(key)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
        Self { publisher, sent: Default::default(), count: 0 }
    }

    /// Republishes `bytes` (a payload of this run) for a tick 3 ahead, sealed with `key`: well
    /// formed, of this run, first in its slot, and not the trial's.
    async fn forge<T: explore::codec::WireMessage>(
        &mut self,
        bytes: &[u8],
        run_id: u64,
        key: &TrialKey,
        retick: impl FnOnce(&mut T) -> u64,
    ) {
        if self.sent.remove(bytes) {
            return;
        }
        let Ok((header, mut body)) = codec::decode::<T>(bytes, Some(run_id), Verify::Unchecked) else {
            return;
        };
        let tick = retick(&mut body);
        let payload = codec::encode_with_header(&body, Header { tick, ..header }, Seal::Key(key)).unwrap();
        self.sent.insert(payload.clone());
        self.publisher.put(payload).await.unwrap();
        self.count += 1;
    }
}

/// A whole trial with `--deploy processes` through the secured router: the launcher and the
/// nodes as their roles, over mutual TLS with passwords, under the access control. A monitor
/// identity forges `explorer`, `pose` and `scan` messages; the router drops them (the drive and
/// the slam node count no unauthenticated payload), while a launcher identity's forged map updates, which the
/// access control allows, reach the explorer and are rejected there as unauthenticated. The
/// trajectory is the in-process one.
#[test]
fn a_trial_through_the_secured_router_gives_the_in_process_result_and_a_monitor_cannot_publish() {
    let Some(certs) = make_certs("trial") else { return };
    let router = TestRouter::open(&certs);
    let reference = run_in_process("cave", "closest-rr", "truth", "secured-inproc", &[]);
    let out = out_dir("secured-proc");
    let (launcher_cfg, node_cfg) = (certs.join("launcher.json5"), certs.join("node.json5"));
    let (child, endpoint) = spawn_deployed(
        "cave",
        "closest-rr",
        "truth",
        &out,
        &[
            "--trial",
            "secured",
            "--connect",
            &router.endpoint,
            "--zenoh-config",
            launcher_cfg.to_str().unwrap(),
            "--node-zenoh-config",
            node_cfg.to_str().unwrap(),
        ],
    );
    assert_eq!(endpoint, router.endpoint);
    let keys = TrialKeys::new("secured", "robot1").unwrap();
    let (denied, allowed) = runtime().block_on(async {
        let monitor = client_with(&endpoint, Some(&certs.join("monitor.json5"))).await;
        let host = client_with(&endpoint, Some(&certs.join("launcher.json5"))).await;
        // A monitor may query a trial's configuration and subscribe to its keys.
        let spec = fetch_spec(&monitor, &keys).await;
        let sub = |ch: Channel| monitor.declare_subscriber(keys.channel(ch));
        let (explorer, scan, map, status) =
            (sub(Channel::Explorer).await.unwrap(), sub(Channel::Scan).await.unwrap(),
             sub(Channel::MapUpdate).await.unwrap(), sub(Channel::Status).await.unwrap());
        let pose = sub(Channel::Pose).await.unwrap();
        let own_key = TrialKey::generate().unwrap();
        let mut on_explorer = Forger::new(&monitor, keys.channel(Channel::Explorer)).await;
        let mut on_scan = Forger::new(&monitor, keys.channel(Channel::Scan)).await;
        let mut on_pose = Forger::new(&monitor, keys.channel(Channel::Pose)).await;
        let mut on_map = Forger::new(&host, keys.channel(Channel::MapUpdate)).await;
        let deadline = tokio::time::Instant::now() + Duration::from_secs(240);
        let run = spec.run_id;
        loop {
            tokio::select! {
                s = explorer.recv_async() => {
                    let b = s.unwrap().payload().to_bytes().into_owned();
                    on_explorer.forge(&b, run, &own_key, |t: &mut explore::codec::ExplorerTick| {
                        t.status.tick += 3;
                        t.status.tick
                    }).await;
                }
                s = scan.recv_async() => {
                    let b = s.unwrap().payload().to_bytes().into_owned();
                    on_scan.forge(&b, run, &own_key, |t: &mut explore::message::Scan| { t.tick += 3; t.tick }).await;
                }
                s = pose.recv_async() => {
                    let b = s.unwrap().payload().to_bytes().into_owned();
                    on_pose.forge(&b, run, &own_key, |t: &mut explore::message::PoseEstimate| { t.tick += 3; t.tick }).await;
                }
                s = map.recv_async() => {
                    let b = s.unwrap().payload().to_bytes().into_owned();
                    on_map.forge(&b, run, &own_key, |t: &mut explore::message::MapUpdate| { t.tick += 3; t.tick }).await;
                }
                s = status.recv_async() => {
                    let b = s.unwrap().payload().to_bytes().into_owned();
                    let d = codec::decode::<explore::message::TrialStatus>(&b, Some(run), Verify::Unchecked);
                    if d.is_ok_and(|(_, st)| st.state != explore::message::TrialState::Running) {
                        break;
                    }
                }
                _ = tokio::time::sleep_until(deadline) => panic!("the trial did not finish in 240 s"),
            }
        }
        let _ = monitor.close().await;
        let _ = host.close().await;
        (on_explorer.count + on_scan.count + on_pose.count, on_map.count)
    });
    let o = child.wait_bounded(Duration::from_secs(120));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_result(&reference, &summary(&out), "through the secured router");
    let ticks = reference["ticks"].as_u64().unwrap();
    assert!(denied >= ticks, "the monitor heard the trial and forged: {denied} over {ticks} ticks");
    assert!(allowed >= ticks / 2, "the host identity forged map updates: {allowed} over {ticks} ticks");
    let deploy: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("deploy.json")).unwrap()).unwrap();
    for node in ["sensor", "drive", "slam", "explorer"] {
        // A configuration of their own (certificates, access rules): clients of the router only.
        assert_eq!(deploy["nodes"][node]["peer_links"], 0, "{node} linked past the secured router");
    }
    let unauthenticated = |node: &str| deploy["nodes"][node]["rejected"]["unauthenticated"].as_u64().unwrap();
    assert_eq!(unauthenticated("drive"), 0, "no forged explorer or pose message reached the drive");
    assert_eq!(unauthenticated("slam"), 0, "no forged scan reached the slam node");
    let seen = unauthenticated("explorer");
    assert!(
        seen >= allowed / 2 && seen <= allowed,
        "the explorer rejected {seen} of {allowed} forged map updates"
    );
}

/// Whoever lacks a part of an identity is refused by the router: no certificate, a certificate
/// of another CA, the right certificate with a wrong password or none, plain TCP on its port.
/// The same role with everything right is let in (and may query a liveliness token).
#[test]
fn clients_without_a_valid_certificate_or_password_are_refused() {
    let Some(certs) = make_certs("refused") else { return };
    let Some(other) = make_certs("refused-other") else { return };
    let router = TestRouter::open(&certs);
    let monitor = std::fs::read_to_string(certs.join("monitor.json5")).unwrap();
    let password = monitor.split("password: \"").nth(1).unwrap().split('"').next().unwrap().to_string();
    let write = |name: &str, text: String| {
        let path = certs.join(format!("{name}.json5"));
        std::fs::write(&path, text).unwrap();
        path
    };
    let ca = certs.join("ca.pem").display().to_string();
    let cases = [
        (
            "no client certificate",
            write(
                "no-cert",
                monitor
                    .replace("enable_mtls: true", "enable_mtls: false")
                    .lines()
                    .filter(|l| !l.contains("connect_certificate") && !l.contains("connect_private_key"))
                    .collect::<Vec<_>>()
                    .join("\n"),
            ),
        ),
        (
            "a certificate of another CA",
            write(
                "other-ca",
                std::fs::read_to_string(other.join("monitor.json5"))
                    .unwrap()
                    .replace(&other.join("ca.pem").display().to_string(), &ca),
            ),
        ),
        (
            "a wrong password",
            write("wrong-password", monitor.replace(&password, "0123456789abcdef0123456789abcdef")),
        ),
        (
            "no user and password",
            write(
                "no-password",
                monitor.lines().filter(|l| !l.contains("usrpwd")).collect::<Vec<_>>().join("\n"),
            ),
        ),
    ];
    let plain = router.endpoint.replace("quic/", "tcp/");
    runtime().block_on(async {
        let open = |file: Option<PathBuf>, endpoint: String| async move {
            let options =
                SessionOptions { connect: vec![endpoint], config_file: file, ..SessionOptions::default() };
            tokio::time::timeout(Duration::from_secs(30), open_session(&options))
                .await
                .expect("an answer within 30 s")
        };
        for (what, file) in &cases {
            // Refused by the router (the session cannot open), not by a check of its own file.
            match open(Some(file.clone()), router.endpoint.clone()).await {
                Err(e @ TransportError::Open { .. }) => eprintln!("{what}: {e}"),
                Err(e) => panic!("a client with {what}: not the router's refusal: {e}"),
                Ok(_) => panic!("a client with {what} was let in"),
            }
        }
        assert!(
            matches!(open(None, plain).await, Err(TransportError::Open { .. })),
            "plain TCP on the QUIC port was let in"
        );
        // The right certificate and password: in, and able to do what a monitor does.
        let s = open(Some(certs.join("monitor.json5")), router.endpoint.clone())
            .await
            .expect("the monitor is let in");
        let replies = s.liveliness().get("explore/*/*/node/*").await.unwrap();
        let _ = tokio::time::timeout(Duration::from_secs(5), replies.recv_async()).await;
        let _ = s.close().await;
    });
}

/// `explore run --deploy processes --listen quic/127.0.0.1:0` with `zenoh_args`, which must
/// fail at start-up: its one `error:` line (nothing written in its output directory).
fn start_up_error(name: &str, zenoh_args: &[&str]) -> String {
    let out = out_dir(name);
    let o = Command::new(EXPLORE)
        .args(run_args("cave", "closest", "truth", &out))
        .args(["--deploy", "processes", "--listen", "quic/127.0.0.1:0"])
        .args(zenoh_args)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(!out.join("summary.json").exists());
    let stderr = String::from_utf8_lossy(&o.stderr);
    stderr.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("{stderr}")).to_string()
}

/// A router configuration whose access control names a subject it does not define ends
/// `explore run` at start-up with one `error:` line naming the file and the key.
#[test]
fn an_unknown_acl_subject_is_named_at_start_up() {
    let Some(certs) = make_certs("acl") else { return };
    let text = std::fs::read_to_string(certs.join("router.json5")).unwrap();
    let bad = certs.join("bad-router.json5");
    std::fs::write(&bad, text.replacen("subjects: [\"monitors\"]", "subjects: [\"watchers\"]", 1)).unwrap();
    let line = start_up_error("unknown-acl", &["--zenoh-config", bad.to_str().unwrap()]);
    assert!(
        line.contains("bad-router.json5: access_control/policies/subjects:") && line.contains("\"watchers\""),
        "{line}"
    );
}

/// A configuration naming a certificate that is not there ends with an error naming the file and
/// the key, at start-up, before any node starts.
#[test]
fn a_missing_certificate_is_named_at_start_up() {
    let Some(certs) = make_certs("missing") else { return };
    let text = std::fs::read_to_string(certs.join("node.json5")).unwrap().replace("/node.pem", "/gone.pem");
    let bad = certs.join("bad-node.json5");
    std::fs::write(&bad, text).unwrap();
    let router = certs.join("router.json5");
    let line = start_up_error(
        "missing-cert",
        &["--zenoh-config", router.to_str().unwrap(), "--node-zenoh-config", bad.to_str().unwrap()],
    );
    assert!(
        line.contains("bad-node.json5: transport/link/tls/connect_certificate:") && line.contains("gone.pem"),
        "{line}"
    );
}
