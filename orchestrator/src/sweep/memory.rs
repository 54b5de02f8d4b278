//! How many runs a sweep worker may hold at once.
//!
//! A batch over shm keeps every one of its runs' step records until the run
//! ends (≈ 1 kB per step: a 60 s crossing at 1 ms takes ≈ 58 MB, 64 of them
//! 3.7 GB per worker). The sweep lowers its batch so that all workers'
//! records fit in a budget (`vbi sweep --batch-memory-mb`), by default half
//! of the memory this process may still take: the smaller of the machine's
//! available memory (`MemAvailable`) and what its memory cgroup (v2
//! `memory.max`, v1 `memory.limit_in_bytes`, on this cgroup and every
//! parent: what a Slurm job's `--mem` sets) leaves. The results do not
//! depend on the batch, only the memory and the wall time do.

use std::path::{Path, PathBuf};

/// The memory this process may still take, bytes: the smaller of
/// `MemAvailable` and the room left under every memory cgroup limit above
/// it; `None` where neither can be read (not Linux).
#[must_use]
pub fn available() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let cgroups = std::fs::read_to_string("/proc/self/cgroup").ok();
    let machine = meminfo.as_deref().and_then(mem_available);
    let limit = cgroups
        .as_deref()
        .and_then(|c| cgroup_room(c, Path::new("/sys/fs/cgroup")));
    match (machine, limit) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// `MemAvailable` of a `/proc/meminfo` text, bytes.
fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// The least room (limit − usage) under the memory limits of this process's
/// cgroup and its parents, read below `root` (`/sys/fs/cgroup`): cgroup v2
/// (`0::PATH`, `memory.max` / `memory.current`) or v1 (`N:…memory…:PATH`,
/// `memory/PATH/memory.limit_in_bytes` / `memory.usage_in_bytes`). `None`
/// without any limit ("max", or v1's "unlimited" near `i64::MAX`).
fn cgroup_room(proc_self_cgroup: &str, root: &Path) -> Option<u64> {
    let mut dirs: Vec<(PathBuf, &str, &str)> = Vec::new();
    for line in proc_self_cgroup.lines() {
        let mut parts = line.splitn(3, ':');
        let (Some(id), Some(controllers), Some(path)) = (parts.next(), parts.next(), parts.next())
        else {
            continue;
        };
        let rel = path.trim_start_matches('/');
        if id == "0" && controllers.is_empty() {
            dirs.push((root.join(rel), "memory.max", "memory.current"));
        } else if controllers.split(',').any(|c| c == "memory") {
            dirs.push((
                root.join("memory").join(rel),
                "memory.limit_in_bytes",
                "memory.usage_in_bytes",
            ));
        }
    }
    let mut least: Option<u64> = None;
    for (dir, limit_file, usage_file) in dirs {
        // This cgroup and each parent up to the hierarchy's root.
        let top = dir
            .ancestors()
            .position(|d| d == root || d == root.join("memory"))
            .unwrap_or(0);
        for d in dir.ancestors().take(top + 1) {
            let read = |f: &str| -> Option<u64> {
                std::fs::read_to_string(d.join(f)).ok()?.trim().parse().ok()
            };
            // "max" (v2) does not parse; v1 writes a huge number instead.
            let Some(limit) = read(limit_file).filter(|&l| l < (1 << 60)) else {
                continue;
            };
            let room = limit.saturating_sub(read(usage_file).unwrap_or(0));
            least = Some(least.map_or(room, |r| r.min(room)));
        }
    }
    least
}

/// What the workers' step records may take together by default: half of
/// [`available`], bytes.
#[must_use]
pub fn default_budget() -> Option<u64> {
    available().map(|a| a / 2)
}

/// The runs per batch that keep `workers` workers' records within `budget`
/// bytes, each run holding `run_bytes`: at most `requested`, at least 1 (a
/// single run is never refused: it would need the memory alone as well).
/// Unknown memory leaves `requested`.
#[must_use]
pub fn batch_within(
    requested: usize,
    run_bytes: u64,
    budget: Option<u64>,
    workers: usize,
) -> usize {
    let Some(budget) = budget else {
        return requested;
    };
    let per_worker = budget / workers.max(1) as u64;
    let fits = usize::try_from(per_worker / run_bytes.max(1)).unwrap_or(usize::MAX);
    requested.min(fits).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records of 64 runs of 60 s at 1 ms (≈ 58 MB each) in 2 workers: with
    /// 12 GiB for records all fit; with 2 GiB (half a 4 GiB job limit) each
    /// worker keeps 1 GiB, 18 runs; with too little for one run, one run at
    /// a time; with unknown memory what was asked.
    #[test]
    fn a_batch_is_lowered_to_what_the_budget_holds() {
        let run = 60_001 * 976;
        assert_eq!(batch_within(64, run, Some(12 << 30), 2), 64);
        assert_eq!(batch_within(64, run, Some(2 << 30), 2), 18);
        assert_eq!(batch_within(64, run, Some(25 << 20), 2), 1);
        assert_eq!(batch_within(64, run, None, 2), 64);
        assert_eq!(batch_within(8, 1, Some(1 << 30), 1), 8);
    }

    #[test]
    fn mem_available_is_read_in_kilobytes() {
        let text = "MemTotal:       24681168 kB\nMemFree:        23167520 kB\nMemAvailable:   24145868 kB\n";
        assert_eq!(mem_available(text), Some(24_145_868 * 1024));
        assert_eq!(mem_available("MemTotal: 1 kB\n"), None);
    }

    /// A cgroup tree written below a temporary root: v2 with a limit on the
    /// parent only ("max" on the leaf), v1 with a limit on the leaf; the
    /// least room wins, and no limit anywhere is `None`.
    #[test]
    fn the_least_room_under_any_cgroup_limit_above_counts() {
        let root = std::env::temp_dir().join(format!("vbi-cgroup-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let write = |p: &Path, f: &str, v: &str| {
            std::fs::create_dir_all(p).unwrap();
            std::fs::write(p.join(f), v).unwrap();
        };
        let job = root.join("slurm/job_7");
        let step = job.join("step_0");
        write(&job, "memory.max", "4294967296\n");
        write(&job, "memory.current", "1073741824\n");
        write(&step, "memory.max", "max\n");
        write(&step, "memory.current", "1000\n");
        assert_eq!(
            cgroup_room("0::/slurm/job_7/step_0\n", &root),
            Some(3 << 30)
        );
        let v1 = root.join("memory/batch");
        write(&v1, "memory.limit_in_bytes", "2147483648\n");
        write(&v1, "memory.usage_in_bytes", "536870912\n");
        write(
            &root.join("memory"),
            "memory.limit_in_bytes",
            "9223372036854771712\n",
        );
        assert_eq!(
            cgroup_room("4:memory:/batch\n3:cpu:/\n", &root),
            Some(3 << 29)
        );
        // Both hierarchies: the smaller room.
        assert_eq!(
            cgroup_room("4:memory:/batch\n0::/slurm/job_7/step_0\n", &root),
            Some(3 << 29)
        );
        assert_eq!(cgroup_room("0::/\n", &root), None);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
