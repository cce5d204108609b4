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
}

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

/// `VmRSS` and `VmHWM` of this process in KiB (0 where /proc is not available).
pub fn read_vm_kib() -> (u64, u64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}
