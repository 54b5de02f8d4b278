//! Build script shared by the three binaries (`vbi`, `vehicle-proc`,
//! `bridge-proc`): on Linux with glibc they are linked as position-dependent
//! executables.
//!
//! Why: a position-independent executable of this size carries ≈ 26 000
//! relative relocations, which the loader applies at every start by writing
//! ≈ 440 kB of `.data.rel.ro` (≈ 110 copy-on-write page faults; `vbi
//! --version` 249 → 135 faults, ≈ 0.6 ms less CPU per process on the 2-core
//! machine). A co-simulation starts three processes per run. The code itself
//! is still compiled position-independent; only the executables' load
//! address is fixed. `VBI_PIE=1` at build time keeps the default PIE
//! (README, Performance: "Process start").
fn main() {
    println!("cargo:rerun-if-env-changed=VBI_PIE");
    let target = |key: &str| std::env::var(key).unwrap_or_default();
    let wanted_pie = std::env::var_os("VBI_PIE").is_some_and(|v| v != "0");
    if target("CARGO_CFG_TARGET_OS") == "linux"
        && target("CARGO_CFG_TARGET_ENV") == "gnu"
        && !wanted_pie
    {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
}
