//! Progress on stderr, drawn by indicatif on a terminal: the supervisor's bar (failures and
//! retries printed above it) and `run`'s status line. Not on a terminal, plain log lines.

use anyhow::Context;
use explore::experiment::{Progress, ProgressEvent, ProgressObserver, ResultStatus};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The supervisor's bar: `[#####-----] 12/40 done, 2 running, 0 failed, 0 retried, ETA 3m05s`.
const BAR_TEMPLATE: &str = "[{bar:30}] {pos}/{len} done, {msg}";
/// `run`'s status line, the whole line written by the caller.
const LINE_TEMPLATE: &str = "{msg}";

fn fmt_eta(s: f64) -> String {
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

/// A bar on stderr in `template`, or `None` off a terminal.
fn stderr_bar(interactive: bool, template: &str) -> anyhow::Result<Option<ProgressBar>> {
    if !interactive {
        return Ok(None);
    }
    let style = ProgressStyle::with_template(template).context("progress template")?.progress_chars("#-");
    Ok(Some(ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()).with_style(style)))
}

/// The supervisor's progress: the bar on a terminal, one log line per recorded trial otherwise.
pub struct Ui {
    bar: Option<ProgressBar>,
}

impl Ui {
    pub fn new(interactive: bool) -> anyhow::Result<Self> {
        Ok(Self { bar: stderr_bar(interactive, BAR_TEMPLATE)? })
    }

    fn update(&self, p: &Progress) {
        let Some(bar) = &self.bar else { return };
        bar.set_length(p.total as u64);
        bar.set_position((p.done + p.failed) as u64);
        let eta = p.eta_s().map_or("--".into(), fmt_eta);
        bar.set_message(format!(
            "{} running, {} failed, {} retried, ETA {eta}",
            p.running, p.failed, p.retries
        ));
    }

    /// `line` above the bar on a terminal, as a line of the log otherwise.
    fn log(&self, line: &str, p: &Progress) {
        match &self.bar {
            Some(bar) => {
                self.update(p);
                bar.println(line);
            }
            None => tell!("{line}"),
        }
    }

    /// Draws the bar's last state and ends its line, if there is one.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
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
                if self.bar.is_none() || line.status == ResultStatus::Failed {
                    self.log(&text, p);
                } else {
                    self.update(p);
                }
            }
            ProgressEvent::Retrying { trial, attempt, reason } => self.log(
                &format!("{count} retry  {} {} after attempt {attempt}: {reason}", trial.index, trial.key),
                p,
            ),
            ProgressEvent::Rejected { index, reason } => {
                self.log(&format!("{count} rejected an outcome handed back for trial {index}: {reason}"), p)
            }
            ProgressEvent::Started { .. } | ProgressEvent::Tick => self.update(p),
        }
    }
}

/// `run`'s status line redrawn in place on a terminal (`None` off one: the caller logs lines).
pub struct StatusLine {
    bar: Option<ProgressBar>,
}

impl StatusLine {
    pub fn new(interactive: bool) -> anyhow::Result<Self> {
        Ok(Self { bar: stderr_bar(interactive, LINE_TEMPLATE)? })
    }

    /// Shows `line` in place of the last; `last`: the trial's last status, the line is kept.
    pub fn redraw(&self, line: String, last: bool) {
        if let Some(bar) = &self.bar {
            bar.set_message(line);
            if last {
                bar.finish();
            }
        }
    }
}
