//! The supervisor's progress on stderr: a bar redrawn in place on a terminal (failures and
//! retries above it), one log line per recorded trial otherwise.

use explore::experiment::{Progress, ProgressEvent, ProgressObserver, ResultStatus};
use std::io::Write;
use std::time::{Duration, Instant};

/// How often the progress bar is redrawn at most.
const REDRAW_PERIOD: Duration = Duration::from_millis(200);

/// The progress bar on a terminal, plain log lines otherwise.
pub struct Ui {
    interactive: bool,
    last_draw: Instant,
    bar_shown: bool,
}

fn fmt_eta(s: f64) -> String {
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

impl Ui {
    pub fn new(interactive: bool) -> Self {
        Self { interactive, last_draw: Instant::now() - REDRAW_PERIOD, bar_shown: false }
    }

    fn bar(p: &Progress) -> String {
        let finished = p.done + p.failed;
        let width = 30;
        let filled = (finished * width).checked_div(p.total).unwrap_or(width).min(width);
        let eta = p.eta_s().map_or("--".into(), fmt_eta);
        format!(
            "[{}{}] {finished}/{} done, {} running, {} failed, {} retried, ETA {eta}",
            "#".repeat(filled),
            "-".repeat(width - filled),
            p.total,
            p.running,
            p.failed,
            p.retries
        )
    }

    fn log(&mut self, line: &str, p: &Progress) {
        let mut err = std::io::stderr().lock();
        if self.interactive {
            let _ = write!(err, "\r\x1b[2K{line}\n{}", Self::bar(p));
            self.bar_shown = true;
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }

    fn redraw(&mut self, p: &Progress) {
        if self.interactive && self.last_draw.elapsed() >= REDRAW_PERIOD {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[2K{}", Self::bar(p));
            let _ = err.flush();
            self.bar_shown = true;
            self.last_draw = Instant::now();
        }
    }

    /// Ends the bar's line, if one was drawn.
    pub fn finish(&mut self) {
        if self.bar_shown {
            tell!();
        }
    }
}

impl ProgressObserver for Ui {
    fn on_event(&mut self, event: &ProgressEvent<'_>, p: &Progress) {
        let count = format!("[{}/{}]", p.done + p.failed, p.total);
        match event {
            ProgressEvent::Recorded { line } => {
                let text = match (line.status, &line.summary) {
                    (ResultStatus::Ok, Some(s)) => format!(
                        "{count} ok     {} {}: {:.2} m, coverage {:.3}, {} (attempt {})",
                        line.index, line.key, s.path_length_m, s.coverage, s.termination, line.attempts
                    ),
                    _ => format!(
                        "{count} FAILED {} {} after {} attempts: {}",
                        line.index,
                        line.key,
                        line.attempts,
                        line.reason.as_deref().unwrap_or("")
                    ),
                };
                if !self.interactive || line.status == ResultStatus::Failed {
                    self.log(&text, p);
                } else {
                    self.redraw(p);
                }
            }
            ProgressEvent::Retrying { trial, attempt, reason } => self.log(
                &format!("{count} retry  {} {} after attempt {attempt}: {reason}", trial.index, trial.key),
                p,
            ),
            ProgressEvent::Rejected { index, reason } => {
                self.log(&format!("{count} rejected an outcome handed back for trial {index}: {reason}"), p)
            }
            ProgressEvent::Started { .. } | ProgressEvent::Tick => self.redraw(p),
        }
    }
}
