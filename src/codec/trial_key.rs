//! The per-trial message authentication key: every payload ends with an HMAC-SHA256 tag over its
//! header and body under this key (`PROTOCOL.md`, "Authentication"). The key never travels over
//! Zenoh: the launcher hands it to the nodes it starts in their environment
//! ([`TRIAL_KEY_ENV`]), and an operator gives it to nodes started elsewhere as a key file
//! (`--trial-key-file`), made with `explore trial-key FILE`.
//!
//! A key file holds the key's 32 bytes as 64 hexadecimal digits, optionally followed by a newline.

use hmac::{Hmac, Mac};
use sha2::Sha256;
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Bytes of a key, and of a tag.
pub const TRIAL_KEY_LEN: usize = 32;
/// The environment variable that carries the key (hex) to the node processes a launcher starts.
pub const TRIAL_KEY_ENV: &str = "EXPLORE_TRIAL_KEY";

type HmacSha256 = Hmac<Sha256>;

/// A trial's authentication key. Its `Debug` shows nothing of the key.
#[derive(Clone)]
pub struct TrialKey {
    bytes: [u8; TRIAL_KEY_LEN],
    /// The HMAC state after the key's block, cloned for every tag (saves the key schedule).
    mac: HmacSha256,
}

/// Why a key could not be made, read or written.
#[derive(Debug, thiserror::Error)]
pub enum TrialKeyError {
    #[error("a trial key is {TRIAL_KEY_LEN} bytes as 64 hexadecimal digits; {what} holds {found}")]
    Malformed { what: String, found: String },
    #[error("cannot read the trial key file {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("cannot write the trial key file {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("the system's random source failed: {0}")]
    Random(String),
}

impl TrialKey {
    pub fn from_bytes(bytes: [u8; TRIAL_KEY_LEN]) -> Self {
        let mac = HmacSha256::new_from_slice(&bytes).expect("HMAC takes keys of any length");
        Self { bytes, mac }
    }

    /// A fresh key from the operating system's random source.
    pub fn generate() -> Result<Self, TrialKeyError> {
        let mut bytes = [0u8; TRIAL_KEY_LEN];
        getrandom::fill(&mut bytes).map_err(|e| TrialKeyError::Random(e.to_string()))?;
        Ok(Self::from_bytes(bytes))
    }

    /// Parses 64 hexadecimal digits (surrounding whitespace allowed); `what` names the source in
    /// the error.
    pub fn parse_hex(text: &str, what: &str) -> Result<Self, TrialKeyError> {
        let t = text.trim();
        let malformed = |found: String| TrialKeyError::Malformed { what: what.to_string(), found };
        if t.len() != 2 * TRIAL_KEY_LEN {
            return Err(malformed(format!("{} characters", t.chars().count())));
        }
        let mut bytes = [0u8; TRIAL_KEY_LEN];
        for (i, b) in bytes.iter_mut().enumerate() {
            let pair = t.get(2 * i..2 * i + 2).ok_or_else(|| malformed("a non-ASCII character".into()))?;
            *b = u8::from_str_radix(pair, 16)
                .map_err(|_| malformed(format!("the non-hexadecimal {pair:?} at character {}", 2 * i + 1)))?;
        }
        Ok(Self::from_bytes(bytes))
    }

    /// The key as 64 lowercase hexadecimal digits.
    pub fn to_hex(&self) -> String {
        self.bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Reads a key file.
    pub fn read_file(path: &Path) -> Result<Self, TrialKeyError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| TrialKeyError::Read { path: path.to_path_buf(), source })?;
        Self::parse_hex(&text, &path.display().to_string())
    }

    /// Writes the key to a new file readable by its owner only (mode 0600); an existing file is
    /// left as it was and is an error.
    pub fn write_new_file(&self, path: &Path) -> Result<(), TrialKeyError> {
        use std::os::unix::fs::OpenOptionsExt;
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(path)?;
            f.write_all(format!("{}\n", self.to_hex()).as_bytes())?;
            f.sync_all()
        };
        write().map_err(|source| TrialKeyError::Write { path: path.to_path_buf(), source })
    }

    /// The key of a node process: the file `key_file` if given, else the environment variable
    /// [`TRIAL_KEY_ENV`]. `None` when there is neither.
    pub fn from_file_or_env(key_file: Option<&Path>) -> Result<Option<Self>, TrialKeyError> {
        if let Some(path) = key_file {
            return Self::read_file(path).map(Some);
        }
        match std::env::var(TRIAL_KEY_ENV) {
            Ok(hex) => Self::parse_hex(&hex, &format!("the environment variable {TRIAL_KEY_ENV}")).map(Some),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => Err(TrialKeyError::Malformed {
                what: format!("the environment variable {TRIAL_KEY_ENV}"),
                found: "bytes that are not UTF-8".into(),
            }),
        }
    }

    /// The tag of `parts`, concatenated.
    pub fn tag(&self, parts: &[&[u8]]) -> [u8; TRIAL_KEY_LEN] {
        let mut mac = self.mac.clone();
        for p in parts {
            mac.update(p);
        }
        mac.finalize().into_bytes().into()
    }

    /// Whether `tag` is the tag of `parts` (compared in constant time).
    pub fn verifies(&self, parts: &[&[u8]], tag: &[u8]) -> bool {
        let mut mac = self.mac.clone();
        for p in parts {
            mac.update(p);
        }
        mac.verify_slice(tag).is_ok()
    }
}

impl fmt::Debug for TrialKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("TrialKey(…)")
    }
}

impl PartialEq for TrialKey {
    fn eq(&self, other: &Self) -> bool {
        self.bytes == other.bytes
    }
}

impl Eq for TrialKey {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trips_and_bad_text_is_named() {
        let k = TrialKey::from_bytes(std::array::from_fn(|i| (i * 7) as u8));
        assert_eq!(TrialKey::parse_hex(&format!(" {}\n", k.to_hex()), "t").unwrap(), k);
        let short = TrialKey::parse_hex("abcd", "key.txt").unwrap_err().to_string();
        assert!(short.contains("key.txt") && short.contains("4 characters"), "{short}");
        let bad = TrialKey::parse_hex(&"zz".repeat(32), "k").unwrap_err().to_string();
        assert!(bad.contains("\"zz\"") && bad.contains("character 1"), "{bad}");
        let unicode = TrialKey::parse_hex(&format!("é{}", "0".repeat(62)), "k").unwrap_err();
        assert!(unicode.to_string().contains("hexadecimal") || unicode.to_string().contains("ASCII"));
        assert_eq!(format!("{k:?}"), "TrialKey(…)", "Debug shows nothing of the key");
    }

    #[test]
    fn tags_are_hmac_sha256_and_depend_on_every_byte() {
        // RFC 4231 test case 2: key "Jefe", data "what do ya want for nothing?".
        let mut mac = HmacSha256::new_from_slice(b"Jefe").unwrap();
        mac.update(b"what do ya want for nothing?");
        let expected = "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843";
        let hex: String = mac.finalize().into_bytes().iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, expected);
        let k = TrialKey::from_bytes([9; 32]);
        let t = k.tag(&[b"head", b"body"]);
        assert!(k.verifies(&[b"headbody"], &t), "the tag is over the concatenation");
        assert!(!k.verifies(&[b"headbodz"], &t));
        assert!(!TrialKey::from_bytes([8; 32]).verifies(&[b"headbody"], &t));
        assert!(!k.verifies(&[b"headbody"], &t[..31]));
    }

    #[test]
    fn a_key_file_is_written_once_owner_only_and_read_back() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("explore-trial-key-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trial.key");
        let k = TrialKey::generate().unwrap();
        k.write_new_file(&path).unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o600);
        assert_eq!(TrialKey::read_file(&path).unwrap(), k);
        // A node given the file reads it (the environment is not consulted).
        assert_eq!(TrialKey::from_file_or_env(Some(&path)).unwrap(), Some(k.clone()));
        let again = TrialKey::generate().unwrap().write_new_file(&path).unwrap_err().to_string();
        assert!(again.contains("trial.key"), "{again}");
        assert_eq!(TrialKey::read_file(&path).unwrap(), k, "an existing key file is left as it was");
        assert_ne!(TrialKey::generate().unwrap(), k);
        let missing = TrialKey::read_file(&dir.join("none")).unwrap_err().to_string();
        assert!(missing.contains("none"), "{missing}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
