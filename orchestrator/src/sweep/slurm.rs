//! Sweeps on a Slurm cluster: `vbi sweep STUDY.toml --out DIR --slurm`
//! writes an sbatch job-array script whose task `I` runs shard `I/N` of the
//! study into `DIR/shards/I` (the existing `--shard` and resume machinery:
//! a re-queued or re-submitted task skips the runs already in its
//! `results.csv`), and a merge script that joins the shards into `DIR`
//! (`vbi sweep merge`) and writes the HTML report; `--submit` submits both,
//! the merge depending on the whole array (`afterok`).
//!
//! Paths in the scripts are absolute (a batch job starts wherever Slurm puts
//! it); the number of shards is written into the array script, so that
//! re-submitting one task (`sbatch --array=3 array.sbatch`) still runs share
//! 3 of N. Site set-up (modules, scratch) goes in `--slurm-setup` lines.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::spec::{job_scenario, jobs, SweepFile};
use super::{io, SweepError};

/// How the job array is laid out.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// Array tasks = shards (clamped to the number of runs).
    pub tasks: usize,
    /// Parallel runs per task: `--cpus-per-task` and the task's `--jobs`.
    pub cpus_per_task: usize,
    /// Extra `#SBATCH` options for both scripts, e.g. `--partition=short`,
    /// `--time=02:00:00`, `--account=proj42`.
    pub sbatch_options: Vec<String>,
    /// Shell lines run before `vbi` in every job, e.g. `module load gcc`.
    pub setup: Vec<String>,
    /// The `vbi` executable the jobs run (default: this one).
    pub vbi: Option<PathBuf>,
}

/// The scripts written.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SlurmScripts {
    /// `DIR/slurm/array.sbatch`.
    pub array: PathBuf,
    /// `DIR/slurm/merge.sbatch`.
    pub merge: PathBuf,
    /// `DIR/slurm/submit.sh` (both, with the dependency).
    pub submit: PathBuf,
    /// Shard directories, `DIR/shards/1` … `DIR/shards/N`.
    pub shards: Vec<PathBuf>,
    /// Array tasks.
    pub tasks: usize,
    /// Runs of the study.
    pub runs: usize,
}

/// Job ids of a submission.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Submitted {
    /// The array job.
    pub array_job: String,
    /// The merge job (runs after every array task succeeded).
    pub merge_job: String,
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_owned())
    })
}

/// Single-quoted for the shell.
fn sh(p: &Path) -> String {
    let s = p.to_string_lossy();
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Checks the study (every cell's scenario, so a bad axis value fails here
/// and not on the cluster) and writes the scripts into `out/slurm`.
pub fn write_scripts(
    sweep_path: &Path,
    out: &Path,
    opts: &SlurmOptions,
) -> Result<SlurmScripts, SweepError> {
    let s = SweepFile::load(sweep_path)?;
    let base = sweep_path.parent().unwrap_or(Path::new(".")).join(&s.base);
    let all = jobs(&s);
    let mut seen = std::collections::HashSet::new();
    for j in &all {
        if seen.insert(j.cell) {
            job_scenario(&s, &base, j)?;
        }
    }
    let tasks = opts.tasks.clamp(1, all.len().max(1));
    let cpus = opts.cpus_per_task.max(1);
    std::fs::create_dir_all(out).map_err(io(out))?;
    let out = absolute(out);
    let study = absolute(sweep_path);
    let dir = out.join("slurm");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(io(&logs))?;
    let vbi = opts
        .vbi
        .clone()
        .or_else(|| std::env::current_exe().ok())
        .unwrap_or_else(|| PathBuf::from("vbi"));
    let name = study
        .file_stem()
        .map_or_else(|| "sweep".into(), |n| n.to_string_lossy().into_owned())
        .replace(
            |c: char| !c.is_ascii_alphanumeric() && c != '-' && c != '_',
            "_",
        );
    let extra: String = opts
        .sbatch_options
        .iter()
        .map(|o| format!("#SBATCH {o}\n"))
        .collect();
    let setup: String = opts.setup.iter().map(|l| format!("{l}\n")).collect();
    let shards: Vec<PathBuf> = (1..=tasks)
        .map(|i| out.join("shards").join(i.to_string()))
        .collect();
    let array = dir.join("array.sbatch");
    let array_text = format!(
        r#"#!/bin/bash
#SBATCH --job-name=vbi-{name}
#SBATCH --array=1-{tasks}
#SBATCH --ntasks=1
#SBATCH --cpus-per-task={cpus}
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output={logs}/shard-%a.out
{extra}#
# Written by `vbi sweep --slurm` for {study_txt} ({runs} runs).
# Task I runs shard I/{tasks} into {out_txt}/shards/I. A task that is re-queued
# (node failure, preemption) or re-submitted (`sbatch --array=I {array_txt}`)
# resumes: the runs already in its results.csv are skipped.
set -euo pipefail
{setup}VBI=${{VBI:-{vbi}}}
I=${{SLURM_ARRAY_TASK_ID:?run this script as a Slurm array task (sbatch), or set SLURM_ARRAY_TASK_ID}}
"$VBI" sweep {study} --out {out_sh}/shards/"$I" --shard "$I/{tasks}" --jobs "${{SLURM_CPUS_PER_TASK:-{cpus}}}"
"#,
        logs = logs.display(),
        study_txt = study.display(),
        out_txt = out.display(),
        array_txt = dir.join("array.sbatch").display(),
        runs = all.len(),
        vbi = sh(&vbi),
        study = sh(&study),
        out_sh = sh(&out),
    );
    let merge = dir.join("merge.sbatch");
    let shard_list: Vec<String> = shards.iter().map(|p| sh(p)).collect();
    let merge_text = format!(
        r#"#!/bin/bash
#SBATCH --job-name=vbi-{name}-merge
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output={logs}/merge.out
{extra}#
# Written by `vbi sweep --slurm`: joins the {tasks} shards into {out_txt}
# (results.csv, stats, report.md, report.html). Submitted with
# --dependency=afterok:<array job>, so it runs once every task has succeeded.
set -euo pipefail
{setup}VBI=${{VBI:-{vbi}}}
"$VBI" sweep merge {shards} --out {out_sh}
"$VBI" report {out_sh}
"#,
        logs = logs.display(),
        out_txt = out.display(),
        vbi = sh(&vbi),
        shards = shard_list.join(" "),
        out_sh = sh(&out),
    );
    let submit = dir.join("submit.sh");
    let submit_text = format!(
        r#"#!/bin/bash
# Submits the array and the merge job that waits for it (what `--submit` does).
set -euo pipefail
array=$(sbatch --parsable {array})
array=${{array%%;*}}
merge=$(sbatch --parsable --dependency=afterok:"$array" {merge})
echo "array job $array ({tasks} tasks), merge job $merge; results in {out_txt}"
"#,
        array = sh(&array),
        merge = sh(&merge),
        out_txt = out.display(),
    );
    for (p, t) in [
        (&array, &array_text),
        (&merge, &merge_text),
        (&submit, &submit_text),
    ] {
        std::fs::write(p, t).map_err(io(p))?;
        make_executable(p)?;
    }
    Ok(SlurmScripts {
        array,
        merge,
        submit,
        shards,
        tasks,
        runs: all.len(),
    })
}

fn make_executable(p: &Path) -> Result<(), SweepError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).map_err(io(p))?;
    }
    Ok(())
}

/// `sbatch --parsable [extra…] script` → the job id.
fn sbatch(sbatch: &Path, extra: &[String], script: &Path) -> Result<String, SweepError> {
    let fail = |message: String| SweepError::File {
        path: script.to_owned(),
        message,
    };
    let o = Command::new(sbatch)
        .arg("--parsable")
        .args(extra)
        .arg(script)
        .output()
        .map_err(|e| fail(format!("cannot run `{}`: {e}", sbatch.display())))?;
    if !o.status.success() {
        return Err(fail(format!(
            "sbatch failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        )));
    }
    let text = String::from_utf8_lossy(&o.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_owned();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(fail(format!("sbatch printed no job id: `{}`", text.trim())));
    }
    Ok(id)
}

/// Submits the array, then the merge job with `afterok` on it. `sbatch`
/// is `$VBI_SBATCH` or `sbatch` on the `PATH`.
pub fn submit(scripts: &SlurmScripts) -> Result<Submitted, SweepError> {
    let bin = std::env::var_os("VBI_SBATCH").map_or_else(|| PathBuf::from("sbatch"), PathBuf::from);
    let array_job = sbatch(&bin, &[], &scripts.array)?;
    let merge_job = sbatch(
        &bin,
        &[format!("--dependency=afterok:{array_job}")],
        &scripts.merge,
    )?;
    Ok(Submitted {
        array_job,
        merge_job,
    })
}
