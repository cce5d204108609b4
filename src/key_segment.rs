//! The one rule for names that become a segment of a Zenoh key expression (trial ids, robot
//! names, worker ids) or a plain file name sent between hosts: ASCII letters, digits, `-`, `_`
//! and `.`, nothing that a key expression (`*`, `/`, `$`, `?`, `#`) or a path would read as syntax.

/// Whether `c` may stand in a key segment.
pub fn is_segment_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')
}

/// Whether `s` is a non-empty key segment.
pub fn is_key_segment(s: &str) -> bool {
    !s.is_empty() && s.chars().all(is_segment_char)
}

/// `raw` made a key segment: every other character becomes `_` (a trial id derived from a
/// world's file name or an experiment's name).
pub fn key_segment_from(raw: &str) -> String {
    raw.chars().map(|c| if is_segment_char(c) { c } else { '_' }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_keep_their_characters_and_lose_key_syntax() {
        assert!(is_key_segment("cave-closest_rr.seed1"));
        assert!(!is_key_segment(""));
        for bad in ["a/b", "a*", "a$b", "a?b", "a#b", "a b", "é"] {
            assert!(!is_key_segment(bad), "{bad}");
        }
        assert_eq!(key_segment_from("holz 2010/cave*-3"), "holz_2010_cave_-3");
        assert!(is_key_segment(&key_segment_from("x/y z")));
    }
}
