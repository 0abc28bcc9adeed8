//! The one progress bar of the tool: a spinner, the elapsed time, the bar, the count of `unit`
//! done, a message (the current loss, for training) and the time left. Hidden when not wanted,
//! so callers hold an `Option` and never test a flag twice.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `total` `unit`s (for example `"steps"` or `"states"`), labelled `label`, starting
/// at `start`; `None` when `show` is false.
pub fn bar(show: bool, label: &str, total: u64, start: u64, unit: &str) -> Option<ProgressBar> {
    show.then(|| {
        let template = format!(
            "{{spinner}} {label}[{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {unit}  {{msg}}  (eta {{eta}})"
        );
        let b = ProgressBar::new(total);
        b.set_style(ProgressStyle::with_template(&template).expect("a valid template"));
        b.set_position(start);
        b
    })
}

/// Where a job of several stages stands: each stage announced as `stage k/n: what`, with the
/// whole job's elapsed time and the time left, estimated as the mean duration of the finished
/// stages of each kind times the stages of that kind still to run (a kind with none finished
/// yet counts nothing, and the estimate says "at least").
pub struct Stages {
    show: bool,
    kinds: Vec<&'static str>,
    started: std::time::Instant,
    current: Option<(usize, std::time::Instant)>,
    done: Vec<f64>,
}

impl Stages {
    /// A job of the stages `kinds`, in order (for example `["training", "optimum", ...]`);
    /// silent when `show` is false.
    pub fn new(show: bool, kinds: Vec<&'static str>) -> Self {
        Stages {
            show,
            kinds,
            started: std::time::Instant::now(),
            current: None,
            done: Vec::new(),
        }
    }

    /// Ends the running stage, starts the next (of kind `kinds[k]`, described by `what`) and
    /// returns the line it printed.
    pub fn next(&mut self, what: &str) -> String {
        self.end();
        let k = self.done.len();
        self.current = Some((k, std::time::Instant::now()));
        let line = format!(
            "stage {}/{}: {what}; whole job {} elapsed, {}",
            k + 1,
            self.kinds.len(),
            clock(self.started.elapsed().as_secs_f64()),
            self.left(k),
        );
        if self.show {
            eprintln!("{line}");
        }
        line
    }

    /// Ends the running stage.
    pub fn end(&mut self) {
        if let Some((_, t)) = self.current.take() {
            self.done.push(t.elapsed().as_secs_f64());
        }
    }

    /// The estimate of the time left from stage `k` on (see the type's docs).
    fn left(&self, k: usize) -> String {
        if self.done.is_empty() {
            return "time left known after the first stage".into();
        }
        let mut at_least = false;
        let left: f64 = (k..self.kinds.len())
            .map(|j| {
                let same: Vec<f64> = (0..self.done.len())
                    .filter(|&i| self.kinds[i] == self.kinds[j])
                    .map(|i| self.done[i])
                    .collect();
                if same.is_empty() {
                    at_least = true;
                    0.0
                } else {
                    same.iter().sum::<f64>() / same.len() as f64
                }
            })
            .sum();
        format!(
            "{}about {} left",
            if at_least { "at least " } else { "" },
            clock(left)
        )
    }
}

/// `1h02m`, `4m05s` or `12s`.
pub fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, _) => format!("{h}h{m:02}m"),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn hidden_when_not_wanted_and_counts_from_the_start() {
        assert!(super::bar(false, "", 10, 0, "steps").is_none());
        let b = super::bar(true, "optimum ", 10, 3, "states").expect("a bar");
        assert_eq!((b.position(), b.length()), (3, Some(10)));
    }

    /// Stage lines count from 1 of n; the estimate waits for a finished stage, then counts
    /// every stage still to run (an unseen kind as nothing, "at least").
    #[test]
    fn stages_say_where_the_job_stands() {
        let mut s = super::Stages::new(false, vec!["training", "optimum", "training"]);
        let first = s.next("training swirl");
        assert!(
            first.starts_with(
                "stage 1/3: training swirl; whole job 0s elapsed, time left known after"
            ),
            "{first}"
        );
        std::thread::sleep(std::time::Duration::from_millis(30));
        let second = s.next("optimum swirl");
        assert!(
            second.starts_with("stage 2/3") && second.contains("at least about"),
            "{second}"
        );
        s.end();
        assert_eq!(s.done.len(), 2);
        assert!(s.left(2).starts_with("about"), "{}", s.left(2));
        assert_eq!(super::clock(3725.0), "1h02m");
        assert_eq!(super::clock(245.0), "4m05s");
        assert_eq!(super::clock(12.4), "12s");
    }
}
