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

#[cfg(test)]
mod tests {
    #[test]
    fn hidden_when_not_wanted_and_counts_from_the_start() {
        assert!(super::bar(false, "", 10, 0, "steps").is_none());
        let b = super::bar(true, "optimum ", 10, 3, "states").expect("a bar");
        assert_eq!((b.position(), b.length()), (3, Some(10)));
    }
}
