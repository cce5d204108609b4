//! An error and its causes as one line, each cause said once: library errors name their cause in
//! their own message (a failure reason recorded in `results.jsonl` is one `to_string`), and a
//! chain printer that also appended every source would say it twice.

use std::error::Error;

/// `error` and its chain of sources joined by `": "`, leaving out a source whose text the line
/// already holds.
pub fn causes_once(error: &(dyn Error + 'static)) -> String {
    let mut line = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read {path}: {source}")]
    struct ReadError {
        path: String,
        source: std::io::Error,
    }

    #[derive(Debug, thiserror::Error)]
    #[error("--world {0}")]
    struct Context(String, #[source] ReadError);

    #[test]
    fn each_cause_is_said_once_and_none_is_lost() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
        let e = Context("m.yaml".into(), ReadError { path: "m.pgm".into(), source: io });
        assert_eq!(causes_once(&e), "--world m.yaml: cannot read m.pgm: No such file or directory");
        let bare = std::io::Error::other("disk full");
        assert_eq!(causes_once(&bare), "disk full");
    }
}
