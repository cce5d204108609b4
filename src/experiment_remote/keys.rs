//! [`RemoteKeys`]: the key expressions of one experiment under `explore/experiment/<id>` (info, lease,
//! result, liveliness tokens), the id from [`experiment_id`], worker ids checked by [`validate_worker_id`].

use super::RemoteError;

/// The first 16 hex digits of an experiment's SHA-256: its segment in the key space.
pub fn experiment_id(sha256: &str) -> String {
    sha256.chars().take(16).collect()
}

/// A worker id is one key segment: ASCII letters, digits, '-', '_' and '.'.
pub fn validate_worker_id(id: &str) -> Result<(), RemoteError> {
    let ok = id.len() <= 128 && crate::key_segment::is_key_segment(id);
    if ok { Ok(()) } else { Err(RemoteError::WorkerId(id.to_string())) }
}

/// The keys of one experiment, under `explore/experiment/<id>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RemoteKeys {
    root: String,
}

impl RemoteKeys {
    /// The keys of the experiment whose file has SHA-256 `sha256` (hex).
    pub fn new(sha256: &str) -> Self {
        Self { root: format!("explore/experiment/{}", experiment_id(sha256)) }
    }

    pub fn root(&self) -> &str {
        &self.root
    }

    pub fn info(&self) -> String {
        format!("{}/info", self.root)
    }

    pub fn lease(&self) -> String {
        format!("{}/lease", self.root)
    }

    pub fn result(&self) -> String {
        format!("{}/result", self.root)
    }

    pub fn supervisor_token(&self) -> String {
        format!("{}/supervisor", self.root)
    }

    pub fn worker_token(&self, worker: &str) -> String {
        format!("{}/worker/{worker}", self.root)
    }

    pub fn all_worker_tokens(&self) -> String {
        format!("{}/worker/*", self.root)
    }

    /// The worker id of a key from [`Self::all_worker_tokens`].
    pub fn worker_of(&self, key: &str) -> Option<String> {
        key.strip_prefix(&self.root)?.strip_prefix("/worker/").map(str::to_string)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_worker_ids() {
        let k = RemoteKeys::new("0123456789abcdef0123");
        assert_eq!(k.lease(), "explore/experiment/0123456789abcdef/lease");
        assert_eq!(k.worker_of(&k.worker_token("h-1")).as_deref(), Some("h-1"));
        assert_eq!(k.worker_of("explore/experiment/x/worker/a"), None);
        assert!(validate_worker_id("host.a-1_2").is_ok());
        for bad in ["", "a/b", "a*", "a b", "$x"] {
            assert!(validate_worker_id(bad).is_err(), "{bad}");
        }
    }
}
