//! Joining the Zenoh network: [`SessionOptions`], [`open_session`] and [`open_session_listening`] (port 0
//! made a free port); the processes' tokio runtime ([`zenoh_runtime`]).

use super::TransportError;
use std::path::PathBuf;

/// How a process joins the Zenoh network.
#[derive(Debug, Clone, Default)]
pub struct SessionOptions {
    /// Endpoints to connect to (`tcp/HOST:PORT`).
    pub connect: Vec<String>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// A Zenoh JSON5 configuration file; `connect`/`listen` override its endpoints.
    pub config_file: Option<PathBuf>,
    /// `router`, `peer` or `client`; without it: `router` for a process that only listens (the
    /// launcher's embedded default), `peer` for one that listens and connects, `client` otherwise.
    pub mode: Option<String>,
    /// Zenoh's link lease (`transport/link/tx/lease`; default [`ZENOH_LINK_LEASE`]): a link
    /// that carries nothing, not even a keep-alive (four per lease), for this long is closed, and
    /// the liveliness tokens behind it go. So it is how long a cut link, a partition or a frozen
    /// peer takes to be noticed. It overrides the configuration file's.
    pub link_lease: Option<std::time::Duration>,
}

/// Zenoh 1.x's default link lease (`zenoh-config`'s `transport/link/tx/lease`, 10 000 ms).
pub const ZENOH_LINK_LEASE: std::time::Duration = std::time::Duration::from_secs(10);

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

impl SessionOptions {
    /// The Zenoh configuration these options describe. Multicast scouting is off unless a
    /// configuration file says otherwise: every deployment names its endpoints.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, TransportError> {
        for e in self.connect.iter().chain(&self.listen) {
            e.parse::<zenoh::config::EndPoint>()
                .map_err(|err| TransportError::Config(format!("endpoint \"{e}\": {err}")))?;
        }
        let cfg_err = |what: &str, e: zenoh::Error| TransportError::Config(format!("{what}: {e}"));
        let mut config = match &self.config_file {
            Some(path) => {
                zenoh::Config::from_file(path).map_err(|e| cfg_err(&path.display().to_string(), e))?
            }
            None => {
                let mut c = zenoh::Config::default();
                c.insert_json5("scouting/multicast/enabled", "false")
                    .map_err(|e| cfg_err("scouting/multicast/enabled", e))?;
                let mode = match &self.mode {
                    Some(m) => m.clone(),
                    None if !self.listen.is_empty() && self.connect.is_empty() => "router".into(),
                    None if !self.listen.is_empty() => "peer".into(),
                    None => "client".into(),
                };
                c.insert_json5("mode", &format!("\"{mode}\"")).map_err(|e| cfg_err("mode", e))?;
                if mode == "peer" {
                    // Of two peers that learn of each other by gossip, only one dials: both
                    // dialling at once makes two links, and closing the spare one can drop what
                    // is on it.
                    c.insert_json5(
                        "scouting/gossip/autoconnect_strategy",
                        r#"{ peer: { to_router: "always", to_peer: "greater-zid" } }"#,
                    )
                    .map_err(|e| cfg_err("scouting/gossip/autoconnect_strategy", e))?;
                }
                if self.listen.is_empty() {
                    c.insert_json5("listen/endpoints", "[]").map_err(|e| cfg_err("listen/endpoints", e))?;
                }
                c
            }
        };
        if let (Some(m), Some(_)) = (&self.mode, &self.config_file) {
            config.insert_json5("mode", &format!("\"{m}\"")).map_err(|e| cfg_err("mode", e))?;
        }
        if !self.connect.is_empty() {
            config
                .insert_json5("connect/endpoints", &json_list(&self.connect))
                .map_err(|e| cfg_err("connect/endpoints", e))?;
        }
        if !self.listen.is_empty() {
            config
                .insert_json5("listen/endpoints", &json_list(&self.listen))
                .map_err(|e| cfg_err("listen/endpoints", e))?;
        }
        if let Some(lease) = self.link_lease {
            let ms = lease.as_millis();
            if ms < 100 {
                return Err(TransportError::Config(format!(
                    "the link lease must be at least 0.1 s, got {} s",
                    lease.as_secs_f64()
                )));
            }
            config
                .insert_json5("transport/link/tx/lease", &ms.to_string())
                .map_err(|e| cfg_err("transport/link/tx/lease", e))?;
        }
        let origin =
            self.config_file.as_ref().map_or("the default configuration".into(), |p| p.display().to_string());
        super::security_config::check_security(&origin, &config, &self.listen, &self.connect)?;
        Ok(config)
    }

    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if !self.connect.is_empty() {
            parts.push(format!("connect {}", self.connect.join(",")));
        }
        if !self.listen.is_empty() {
            parts.push(format!("listen {}", self.listen.join(",")));
        }
        if let Some(f) = &self.config_file {
            parts.push(format!("config {}", f.display()));
        }
        if parts.is_empty() { "default configuration".into() } else { parts.join("; ") }
    }
}

/// The tokio runtime of every Zenoh process: multi-threaded (Zenoh panics under the
/// current-thread runtime) with two workers, which the nodes' light I/O never outgrows.
pub fn zenoh_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()
}

/// Opens a session; an unreachable endpoint or an invalid configuration is an error, not a hang.
pub async fn open_session(options: &SessionOptions) -> Result<zenoh::Session, TransportError> {
    let config = options.zenoh_config()?;
    zenoh::open(config)
        .await
        .map_err(|e| TransportError::Open { endpoints: options.describe(), message: e.to_string() })
}

/// How many ports a listen endpoint with port 0 tries: a port the system reports free can be
/// taken by another process before Zenoh binds it.
pub const FREE_PORT_TRIES: u32 = 8;

/// The transport of an endpoint whose port [`open_session_listening`] picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PortKind {
    Tcp,
    /// QUIC, over UDP.
    Udp,
}

/// `tcp/HOST:0` or `quic/HOST:0` as `(HOST, the text before the port, its transport)`, the
/// endpoints whose port the system picks.
fn port_zero(endpoint: &str) -> Option<(String, &str, PortKind)> {
    let (rest, kind) = match endpoint.split_once('/')? {
        ("tcp", rest) => (rest, PortKind::Tcp),
        ("quic", rest) => (rest, PortKind::Udp),
        _ => return None,
    };
    let (host, port) = rest.rsplit_once(':')?;
    (port == "0").then(|| {
        (
            host.trim_start_matches('[').trim_end_matches(']').to_string(),
            &endpoint[..endpoint.len() - 1],
            kind,
        )
    })
}

/// A port the system reports free on `host` now, for `kind`.
fn free_port_on(host: &str, kind: PortKind) -> Result<u16, TransportError> {
    let port = match kind {
        PortKind::Tcp => std::net::TcpListener::bind((host, 0)).and_then(|l| l.local_addr()),
        PortKind::Udp => std::net::UdpSocket::bind((host, 0)).and_then(|s| s.local_addr()),
    };
    port.map(|a| a.port()).map_err(|e| TransportError::Config(format!("finding a free port on {host}: {e}")))
}

/// [`open_session`], where each listen endpoint `tcp/HOST:0` (or `quic/HOST:0`) listens on a port the system reports
/// free, and on another one if that was taken before Zenoh bound it (at most [`FREE_PORT_TRIES`]
/// tries; Zenoh 1.x tells a listener's bound port only through its unstable API). Returns the
/// session and its listen endpoints with the ports bound, to tell others.
pub async fn open_session_listening(
    options: &SessionOptions,
) -> Result<(zenoh::Session, Vec<String>), TransportError> {
    let mut tries = 1;
    loop {
        let mut resolved = options.clone();
        for endpoint in &mut resolved.listen {
            if let Some((host, prefix, kind)) = port_zero(endpoint) {
                *endpoint = format!("{prefix}{}", free_port_on(&host, kind)?);
            }
        }
        let picked = resolved.listen != options.listen;
        match open_session(&resolved).await {
            Ok(session) => return Ok((session, resolved.listen)),
            // A port taken meanwhile: others. Any other error fails every try alike.
            Err(TransportError::Open { .. }) if picked && tries < FREE_PORT_TRIES => tries += 1,
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_tcp_endpoints_with_port_0_are_picked() {
        let tcp = PortKind::Tcp;
        assert_eq!(port_zero("tcp/127.0.0.1:0"), Some(("127.0.0.1".into(), "tcp/127.0.0.1:", tcp)));
        assert_eq!(port_zero("tcp/[::1]:0"), Some(("::1".into(), "tcp/[::1]:", tcp)));
        assert_eq!(
            port_zero("quic/localhost:0"),
            Some(("localhost".into(), "quic/localhost:", PortKind::Udp))
        );
        for kept in
            ["tcp/127.0.0.1:7447", "tcp/127.0.0.1:10", "udp/127.0.0.1:0", "tls/127.0.0.1:0", "nonsense"]
        {
            assert_eq!(port_zero(kept), None, "{kept}");
        }
    }
}
