//! The figures measured so far, their progress lines, and the table they print as.

/// One measured figure with its target, in the unit its key names.
pub(super) struct Figure {
    pub(super) key: &'static str,
    pub(super) value: f64,
    pub(super) target: Option<f64>,
    pub(super) what: &'static str,
}

/// The figures measured so far, in the order they are printed.
#[derive(Default)]
pub(super) struct Report {
    pub(super) figures: Vec<Figure>,
    pub(super) skipped: Vec<(&'static str, String)>,
}

impl Report {
    pub(super) fn add(
        &mut self,
        key: &'static str,
        value: f64,
        target: Option<f64>,
        what: &'static str,
    ) {
        progress(&format!("  {key} = {}", format_value(value)));
        self.figures.push(Figure {
            key,
            value,
            target,
            what,
        });
    }

    pub(super) fn skip(&mut self, key: &'static str, why: impl Into<String>) {
        let why = why.into();
        progress(&format!("  {key} skipped: {why}"));
        self.skipped.push((key, why));
    }

    pub(super) fn value(&self, key: &str) -> Option<f64> {
        self.figures.iter().find(|f| f.key == key).map(|f| f.value)
    }
}

pub(super) fn progress(message: &str) {
    eprintln!("bench: {message}");
}

fn format_value(value: f64) -> String {
    if value >= 100.0 {
        format!("{value:.1}")
    } else if value >= 1.0 {
        format!("{value:.3}")
    } else {
        format!("{value:.4}")
    }
}

pub(super) fn print_table(report: &Report) {
    println!(
        "{:<32} {:>12} {:>10}  {:<4} what",
        "figure", "measured", "target", ""
    );
    for f in &report.figures {
        let (target, verdict) = match f.target {
            Some(t) => (format_value(t), if f.value <= t { "ok" } else { "MISS" }),
            None => (String::from("-"), ""),
        };
        println!(
            "{:<32} {:>12} {:>10}  {:<4} {}",
            f.key,
            format_value(f.value),
            target,
            verdict,
            f.what
        );
    }
    for (key, why) in &report.skipped {
        println!("{key:<32} {:>12} {:>10}        {why}", "skipped", "");
    }
}
