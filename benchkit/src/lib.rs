//! What the workspace's benchmarks share, so that no crate's benchmark depends on another
//! crate's runtime: the state of the machine a figure was taken on. The machine is shared;
//! every benchmark records its load next to its timings.

/// `/proc/loadavg` as one line (the 1, 5 and 15 minute load averages, runnable/total
/// scheduling entities, the newest pid), or `unknown (why)` where it cannot be read.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|e| format!("unknown ({e})"))
}

/// The 1, 5 and 15 minute load averages of [`load_average`] alone, or its `unknown (why)`.
pub fn load_averages() -> String {
    averages(&load_average())
}

fn averages(line: &str) -> String {
    if line.starts_with("unknown") {
        return line.to_string();
    }
    line.split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_load_average_starts_with_three_averages() {
        let line = load_average();
        let averages: Vec<f64> = line
            .split_whitespace()
            .take(3)
            .filter_map(|f| f.parse().ok())
            .collect();
        assert_eq!(averages.len(), 3, "{line}");
        assert!(averages.iter().all(|a| *a >= 0.0), "{line}");
    }

    #[test]
    fn the_load_averages_are_the_first_three_fields() {
        assert_eq!(averages("0.52 0.58 0.59 1/402 12345"), "0.52 0.58 0.59");
        assert_eq!(averages("unknown (gone)"), "unknown (gone)");
        let three = load_averages();
        assert_eq!(three.split_whitespace().count(), 3, "{three}");
    }
}
