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
}
