//! Benchmark (in progress).
use std::path::PathBuf;
/// Bench configuration.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Quick.
    pub quick: bool,
    /// JSON path.
    pub json: PathBuf,
    /// WTA dir.
    pub wta_dir: PathBuf,
}
/// Runs.
pub fn run(_c: &BenchConfig) -> anyhow::Result<()> {
    anyhow::bail!("not yet")
}
