//! Lays out the functions the swarm's processes run each tick next to each other in the
//! binary (`hot-code.txt`, robots' first, written by `scripts/hot-code.sh`), so that a robot's
//! tick runs on a few pages of code: at 1000 robot processes every page a robot touches is a
//! TLB miss after each context switch. The list goes to lld (`--symbol-ordering-file`), the
//! linker rustc uses on x86_64 Linux; names no longer in the build are skipped. Nothing is
//! passed when a linker or linker flags of one's own are configured (they may not be lld).

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let list = std::path::Path::new(&dir).join("hot-code.txt");
    println!("cargo:rerun-if-changed={}", list.display());
    println!("cargo:rerun-if-env-changed=RUSTC_LINKER");
    let var = |k: &str| std::env::var(k).unwrap_or_default();
    let default_lld = var("CARGO_CFG_TARGET_ARCH") == "x86_64"
        && var("CARGO_CFG_TARGET_OS") == "linux"
        && var("CARGO_CFG_TARGET_ENV") == "gnu";
    let own_linker = std::env::var_os("RUSTC_LINKER").is_some() || {
        let flags = var("CARGO_ENCODED_RUSTFLAGS");
        flags.contains("linker") || flags.contains("fuse-ld")
    };
    if default_lld && !own_linker && list.is_file() {
        println!(
            "cargo:rustc-link-arg-bin=orchestrator=-Wl,--symbol-ordering-file={}",
            list.display()
        );
        println!("cargo:rustc-link-arg-bin=orchestrator=-Wl,--no-warn-symbol-ordering");
    }
}
