//! `shm` transport: each slave is a child process (`vehicle-proc`,
//! `bridge-proc`) reached through iceoryx2 zero-copy shared memory
//! (protocol: [`interfaces::shm`]).
//!
//! Failure handling: every wait for a reply checks the child's exit status
//! between short blocking slices (a crash or `kill -9` is seen within tens of
//! milliseconds) and is bounded by a per-request timeout (a hung child). On
//! any failure — and at the end of every run — both children are killed and
//! reaped, and the run's iceoryx2 resources (its `/dev/shm` files and its
//! root directory) are removed. At start, resources left by runs whose
//! orchestrator died are removed as well.

use std::cell::RefCell;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::{ipc, Node, ZeroCopySend};
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use interfaces::shm::{
    self, Batch, Layout, MasterBatchEndpoint, MasterEndpoint, Op, Reply, ReplyWake, Request,
    ShmError, SpinKind, WaitPolicy, FLAG_INPUT, FLAG_RESTORE, FLAG_SAVE,
};
use interfaces::{
    BridgeConfig, BridgeDescription, BuildFailure, CoSimSlave, ContactLoads, DeckResponse,
    InterfaceData, SlaveError, SlaveState, StepOutcome, Ticks, VehicleConfig, VehicleDescription,
};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Where the slave binaries are and how long to wait for them.
#[derive(Clone, Debug)]
pub struct ShmOptions {
    /// The vehicle process (default: `vehicle-proc` next to the `vbi` executable,
    /// or `$VBI_VEHICLE_PROC`).
    pub vehicle_proc: Option<PathBuf>,
    /// The bridge process (default: `bridge-proc` next to `vbi`, or `$VBI_BRIDGE_PROC`).
    pub bridge_proc: Option<PathBuf>,
    /// Longest wait for one reply.
    pub reply_timeout: Duration,
    /// Longest wait for a process to build its model and announce `READY`.
    pub startup_timeout: Duration,
    /// Keep the slave processes after the run, in a pool of this thread, and
    /// re-instantiate them for the next run instead of starting new ones
    /// (sweeps: one vehicle-proc / bridge-proc pair per worker).
    pub reuse_processes: bool,
    /// How long the slaves spin for a request before blocking, µs (`None`:
    /// 200; `$VBI_SLAVE_SPIN_US` overrides; 0: block at once). See
    /// [`interfaces::shm::WaitPolicy`] for the adaptive spin.
    pub slave_spin_us: Option<u64>,
    /// How long the orchestrator spins for a reply before blocking, µs
    /// (`None`: 200; `$VBI_MASTER_SPIN_US` overrides).
    pub master_spin_us: Option<u64>,
    /// Spin in place instead of yielding between polls (for machines with a
    /// core for every process; `$VBI_PURE_SPIN=1` sets it).
    pub pure_spin: bool,
    /// Serial-implicit iterations: the vehicle process hands its contact
    /// loads straight to the bridge process (three hand-offs per iteration
    /// instead of four; the orchestrator reads the loads from the vehicle's
    /// reply). In a batch, a round's vehicle message relays as a whole
    /// (protocol v14): one wake-up of the orchestrator per iteration of all
    /// its runs instead of two. Default on; `$VBI_NO_RELAY=1` turns it off.
    /// Results are bit-identical either way.
    pub relay: bool,
}

impl Default for ShmOptions {
    fn default() -> Self {
        Self {
            vehicle_proc: None,
            bridge_proc: None,
            reply_timeout: Duration::from_secs(1),
            startup_timeout: Duration::from_secs(120),
            reuse_processes: false,
            slave_spin_us: None,
            master_spin_us: None,
            pure_spin: false,
            relay: true,
        }
    }
}

fn env_us(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok())
}

const DEFAULT_SPIN_US: u64 = 200;

impl ShmOptions {
    /// The slaves' spin, µs (see [`ShmOptions::slave_spin_us`]).
    #[must_use]
    pub fn effective_slave_spin_us(&self) -> u64 {
        env_us("VBI_SLAVE_SPIN_US")
            .or(self.slave_spin_us)
            .unwrap_or(DEFAULT_SPIN_US)
    }

    /// The orchestrator's spin, µs.
    #[must_use]
    pub fn effective_master_spin_us(&self) -> u64 {
        env_us("VBI_MASTER_SPIN_US")
            .or(self.master_spin_us)
            .unwrap_or(DEFAULT_SPIN_US)
    }

    /// Whether the vehicle relays its loads to the bridge ([`ShmOptions::relay`]).
    #[must_use]
    pub fn effective_relay(&self) -> bool {
        self.relay && !std::env::var("VBI_NO_RELAY").is_ok_and(|v| v == "1")
    }

    /// Whether waiters spin in place rather than yield.
    #[must_use]
    pub fn effective_pure_spin(&self) -> bool {
        self.pure_spin || std::env::var("VBI_PURE_SPIN").is_ok_and(|v| v == "1")
    }
}

/// Counters of the shm transport in this process (for `vbi bench`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TransportCounters {
    /// Hand-offs between processes on the coupling's path: requests sent,
    /// requests relayed slave to slave, replies waited for.
    pub handoffs: u64,
    /// Replies read off the path: the vehicle's reply to a relayed step,
    /// which the orchestrator reads after the bridge's (it observes the loads).
    pub observed_replies: u64,
    /// Replies found while the orchestrator was spinning.
    pub replies_spun: u64,
    /// Replies that needed a blocking wait (a wake-up).
    pub replies_blocked: u64,
    /// Runs served by a re-instantiated (pooled) process.
    pub reinstantiations: u64,
    /// Slave processes started.
    pub processes_started: u64,
    /// Messages of batches on the path of a round (one per process per
    /// round each way, whatever the batch's size; see
    /// [`crate::transport::batch`]): sent and received by the orchestrator,
    /// and relayed vehicle → bridge in place of the orchestrator's message
    /// to the bridge (the vehicle's reply to a relayed message is read off
    /// the path, not counted).
    pub batch_messages: u64,
}

static HANDOFFS: AtomicU64 = AtomicU64::new(0);
static OBSERVED_REPLIES: AtomicU64 = AtomicU64::new(0);
static BATCH_MESSAGES: AtomicU64 = AtomicU64::new(0);
static REPLIES_SPUN: AtomicU64 = AtomicU64::new(0);
static REPLIES_BLOCKED: AtomicU64 = AtomicU64::new(0);
static REINSTANTIATIONS: AtomicU64 = AtomicU64::new(0);
static PROCESSES_STARTED: AtomicU64 = AtomicU64::new(0);

/// The transport counters of this process so far.
#[must_use]
pub fn counters() -> TransportCounters {
    TransportCounters {
        handoffs: HANDOFFS.load(Ordering::Relaxed),
        observed_replies: OBSERVED_REPLIES.load(Ordering::Relaxed),
        replies_spun: REPLIES_SPUN.load(Ordering::Relaxed),
        replies_blocked: REPLIES_BLOCKED.load(Ordering::Relaxed),
        reinstantiations: REINSTANTIATIONS.load(Ordering::Relaxed),
        processes_started: PROCESSES_STARTED.load(Ordering::Relaxed),
        batch_messages: BATCH_MESSAGES.load(Ordering::Relaxed),
    }
}

/// Failure to start the slave processes.
#[derive(thiserror::Error, Debug)]
pub enum SpawnError {
    /// The binary was not found.
    #[error(
        "{name} not found at {path} (build it with `cargo build --bins`, or pass --{name} PATH)"
    )]
    NotFound {
        /// `vehicle-proc` or `bridge-proc`.
        name: &'static str,
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The process could not build its model (its message and keyed
    /// parameter errors).
    #[error("{name}: {failure}")]
    Build {
        /// Which process.
        name: &'static str,
        /// What it said.
        failure: BuildFailure,
    },
    /// Starting or talking to the process failed.
    #[error("{name}: {message}")]
    Failed {
        /// Which process.
        name: &'static str,
        /// What happened.
        message: String,
    },
}

static RUN_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh run id: `vbi<pid>x<n>`; the orchestrator's pid lets later runs
/// recognise resources of dead runs.
#[must_use]
pub fn new_run_id() -> String {
    format!(
        "vbi{}x{}",
        std::process::id(),
        RUN_COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

fn pid_alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

fn run_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("vbi")?;
    let end = rest.find('x')?;
    rest[..end].parse().ok()
}

/// Removes `/dev/shm` files and root directories of runs whose orchestrator is dead.
pub fn cleanup_stale_runs() -> usize {
    remove_runs_where(|pid| !pid_alive(pid))
}

/// Removes the `/dev/shm` files and root directories of every run of this
/// process (it is ending on a signal: [`crate::termination`]); how many.
pub fn remove_own_runs() -> usize {
    let me = std::process::id();
    remove_runs_where(|pid| pid == me)
}

/// Removes the resources of the runs whose orchestrator's pid `gone` picks.
fn remove_runs_where(gone: impl Fn(u32) -> bool) -> usize {
    let mut removed = 0;
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(pid) = run_pid(&name) {
                if gone(pid) && std::fs::remove_file(e.path()).is_ok() {
                    removed += 1;
                }
            }
        }
    }
    if let Some(root) = shm::root_dir("x").parent() {
        if let Ok(dir) = std::fs::read_dir(root) {
            for e in dir.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if let Some(pid) = run_pid(&name) {
                    if gone(pid) && std::fs::remove_dir_all(e.path()).is_ok() {
                        removed += 1;
                    }
                }
            }
        }
    }
    removed
}

/// `/dev/shm` entries of a run (for cleanup and for tests).
#[must_use]
pub fn shm_files_of(run_id: &str) -> Vec<PathBuf> {
    let prefix = shm::shm_prefix(run_id);
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default()
}

/// The run's iceoryx2 node and resources; removes them when the last user drops.
struct RunResources {
    run_id: String,
    node: Option<Node<ipc::Service>>,
}

impl Drop for RunResources {
    fn drop(&mut self) {
        if let Some(node) = self.node.take() {
            // A killed child leaves its node behind: let iceoryx2 remove it
            // from the services first, then the files go below.
            let _ = node.try_cleanup_dead_nodes();
            drop(node);
        }
        for f in shm_files_of(&self.run_id) {
            let _ = std::fs::remove_file(f);
        }
        let _ = std::fs::remove_dir_all(shm::root_dir(&self.run_id));
    }
}

/// A slave child process.
struct ChildProc {
    name: &'static str,
    child: Child,
    /// Configuration lines go here; closing it (end-of-file) tells the child
    /// that no more runs come (or that the orchestrator is gone).
    stdin: Option<ChildStdin>,
    /// Lines the child prints on stdout (`READY …` / `FAILED …`), read by a
    /// helper thread so that every wait for them is bounded.
    stdout_lines: std::sync::mpsc::Receiver<String>,
}

/// Slave processes started and not yet reaped (pids), so that a signal
/// ending `vbi` ([`crate::termination`]) can end them at once, whatever they
/// are computing. A pid leaves before its process is reaped, so no pid here
/// can have been reused by another process.
static LIVE_CHILDREN: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());

fn live_children() -> std::sync::MutexGuard<'static, Vec<u32>> {
    LIVE_CHILDREN
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Kills every slave process this process started and has not reaped
/// (SIGKILL) and reaps them (waiting at most `within`); how many. For
/// [`crate::termination`]: the process ends next.
pub fn kill_own_children(within: Duration) -> usize {
    // Held throughout: no other thread reaps one of them meanwhile.
    let mut live = live_children();
    let mut pending: Vec<i32> = live.iter().filter_map(|&p| i32::try_from(p).ok()).collect();
    for &pid in &pending {
        // SAFETY: kill(2) on a pid this process started and has not reaped:
        // it cannot name another process.
        unsafe {
            libc::kill(pid, libc::SIGKILL);
        }
    }
    let killed = pending.len();
    let until = Instant::now() + within;
    while !pending.is_empty() && Instant::now() < until {
        pending.retain(|&pid| {
            let mut status = 0;
            // SAFETY: waitpid(2) on our own child, status written by the kernel.
            let r = unsafe { libc::waitpid(pid, &raw mut status, libc::WNOHANG) };
            r == 0
        });
        if !pending.is_empty() {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    // The reaped ones leave (see LIVE_CHILDREN).
    live.retain(|&p| i32::try_from(p).is_ok_and(|p| pending.contains(&p)));
    killed
}

impl ChildProc {
    fn new(
        name: &'static str,
        child: Child,
        stdin: Option<ChildStdin>,
        stdout_lines: std::sync::mpsc::Receiver<String>,
    ) -> Self {
        live_children().push(child.id());
        Self {
            name,
            child,
            stdin,
            stdout_lines,
        }
    }

    /// `Child::try_wait`, which reaps an exited child: its pid leaves
    /// [`LIVE_CHILDREN`] first.
    fn try_reap(&mut self) -> std::io::Result<Option<std::process::ExitStatus>> {
        let pid = self.child.id();
        let mut live = live_children();
        let r = self.child.try_wait();
        if matches!(r, Ok(Some(_))) {
            live.retain(|&p| p != pid);
        }
        r
    }

    fn exit_message(&mut self) -> Option<String> {
        match self.try_reap() {
            Ok(Some(status)) => Some(describe_exit(self.name, self.child.id(), status)),
            Ok(None) => None,
            Err(e) => Some(format!(
                "{} (pid {}): cannot query status: {e}",
                self.name,
                self.child.id()
            )),
        }
    }

    fn kill(&mut self) {
        if let Ok(None) = self.try_reap() {
            let _ = self.child.kill();
        }
        let pid = self.child.id();
        // Out of the list before it is reaped (see LIVE_CHILDREN).
        live_children().retain(|&p| p != pid);
        let _ = self.child.wait();
        self.stdin = None;
    }

    /// Ends the child politely: end-of-file on its stdin, a moment to exit by
    /// itself, then kill.
    fn close(&mut self) {
        self.stdin = None;
        let until = Instant::now() + Duration::from_millis(500);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.try_reap() {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        self.kill();
    }

    /// Sends one configuration line and waits for the `READY <json>` answer.
    fn instantiate<C: Serialize, N: DeserializeOwned>(
        &mut self,
        config: &C,
        timeout: Duration,
    ) -> Result<N, SpawnError> {
        let line = serde_json::to_string(config).expect("config serialises");
        self.send_line(&line)?;
        let answer = self.answer(timeout)?;
        self.parse_answer(&answer)
    }

    /// Sends a batch line (the configurations as one JSON array) and reads
    /// one answer per model. Outer error: the process failed; inner: the
    /// model was refused.
    fn instantiate_batch<C: Serialize, N: DeserializeOwned>(
        &mut self,
        configs: &[&C],
        timeout: Duration,
    ) -> Result<Vec<Result<N, SpawnError>>, SpawnError> {
        let line = serde_json::to_string(configs).expect("configs serialise");
        self.send_line(&line)?;
        configs
            .iter()
            .map(|_| {
                let answer = self.answer(timeout)?;
                Ok(self.parse_answer(&answer))
            })
            .collect()
    }

    fn send_line(&mut self, line: &str) -> Result<(), SpawnError> {
        let name = self.name;
        let failed = |message: String| SpawnError::Failed { name, message };
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(failed("its control pipe is closed".into()));
        };
        writeln!(stdin, "{line}")
            .and_then(|()| stdin.flush())
            .map_err(|e| failed(format!("sending configuration: {e}")))
    }

    /// The next line on the child's stdout, within `timeout`.
    fn answer(&mut self, timeout: Duration) -> Result<String, SpawnError> {
        let name = self.name;
        let failed = |message: String| SpawnError::Failed { name, message };
        let started = Instant::now();
        loop {
            match self.stdout_lines.recv_timeout(Duration::from_millis(20)) {
                Ok(l) => return Ok(l),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Some(m) = self.exit_message() {
                        return Err(failed(format!("{m} before it was ready")));
                    }
                    if started.elapsed() > timeout {
                        return Err(failed(format!("not ready within {timeout:?}")));
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    // Closed stdout: the process is ending; say how if it has.
                    std::thread::sleep(Duration::from_millis(20));
                    let m = self
                        .exit_message()
                        .unwrap_or_else(|| "closed its output".into());
                    return Err(failed(format!("{m} before it was ready")));
                }
            }
        }
    }

    /// `READY <json>` → the description; `FAILED <json>` → the refusal.
    fn parse_answer<N: DeserializeOwned>(&self, answer: &str) -> Result<N, SpawnError> {
        let name = self.name;
        let failed = |message: String| SpawnError::Failed { name, message };
        let ready = answer.trim_end();
        if let Some(json) = ready.strip_prefix("READY ") {
            return serde_json::from_str(json)
                .map_err(|e| failed(format!("unreadable READY line: {e}")));
        }
        let msg = ready.strip_prefix("FAILED ").unwrap_or(ready).to_owned();
        if let Ok(failure) = serde_json::from_str::<BuildFailure>(&msg) {
            return Err(SpawnError::Build { name, failure });
        }
        Err(failed(if msg.is_empty() {
            "exited before it was ready".into()
        } else {
            msg
        }))
    }
}

impl Drop for ChildProc {
    fn drop(&mut self) {
        self.kill();
    }
}

fn describe_exit(name: &str, pid: u32, status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (_, Some(9)) => format!("{name} (pid {pid}) was killed (signal 9, SIGKILL)"),
        (_, Some(sig)) => format!("{name} (pid {pid}) died from signal {sig}"),
        (Some(code), _) => format!("{name} (pid {pid}) exited with status {code}"),
        _ => format!("{name} (pid {pid}) ended"),
    }
}

/// Forwards a slave process's stderr into this process's log: lines
/// `LEVEL message` (`ERROR`, `WARN`, `INFO`, `DEBUG`, `TRACE`; what vbi's
/// slaves write, see interfaces/PROTOCOL.md) at that level, target `slave`,
/// prefixed with the process; any other line (a panic, a foreign slave's
/// output) as it is, to stderr.
fn forward_stderr(name: &'static str, stderr: std::process::ChildStderr) {
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let t = line.trim_start();
            let (level, rest) = t.split_once(' ').unwrap_or((t, ""));
            let rest = rest.trim_start();
            match level {
                "ERROR" => tracing::error!(target: "slave", "{name}: {rest}"),
                "WARN" => tracing::warn!(target: "slave", "{name}: {rest}"),
                "INFO" => tracing::info!(target: "slave", "{name}: {rest}"),
                "DEBUG" => tracing::debug!(target: "slave", "{name}: {rest}"),
                "TRACE" => tracing::trace!(target: "slave", "{name}: {rest}"),
                _ => eprintln!("{line}"),
            }
        }
    });
}

fn locate(name: &'static str, explicit: Option<&Path>, env: &str) -> Result<PathBuf, SpawnError> {
    let path = explicit
        .map(Path::to_owned)
        .or_else(|| std::env::var_os(env).map(PathBuf::from))
        .unwrap_or_else(|| {
            std::env::current_exe()
                .ok()
                .and_then(|p| p.parent().map(|d| d.join(name)))
                .unwrap_or_else(|| PathBuf::from(name))
        });
    if path.exists() {
        Ok(path)
    } else {
        Err(SpawnError::NotFound { name, path })
    }
}

/// Starts slave process `name` of this run (`binary --run-id ID …`), with
/// its stdout read by a helper thread and its stderr forwarded to the log.
fn start_child(
    name: &'static str,
    binary: &Path,
    resources: &Rc<RefCell<RunResources>>,
    opts: &ShmOptions,
    extra_args: &[String],
) -> Result<ChildProc, SpawnError> {
    let failed = |message: String| SpawnError::Failed { name, message };
    let run_id = resources.borrow().run_id.clone();
    let spin = opts.effective_slave_spin_us();
    let mut command = Command::new(binary);
    command.arg("--run-id").arg(&run_id);
    if spin > 0 {
        command.arg("--spin-us").arg(spin.to_string());
    }
    if opts.effective_pure_spin() {
        command.arg("--pure-spin");
    }
    let mut child = command
        .args(extra_args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| failed(format!("cannot start {}: {e}", binary.display())))?;
    PROCESSES_STARTED.fetch_add(1, Ordering::Relaxed);
    let stdin = child.stdin.take().expect("piped stdin");
    let stdout = child.stdout.take().expect("piped stdout");
    forward_stderr(name, child.stderr.take().expect("piped stderr"));
    let (tx, stdout_lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Ok(ChildProc::new(name, child, Some(stdin), stdout_lines))
}

/// A live slave process with its ports: what a pool keeps between runs
/// (opaque).
pub struct SlaveProcess<I, O>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    child: ChildProc,
    endpoint: MasterEndpoint<I, O>,
    binary: PathBuf,
    resources: Rc<RefCell<RunResources>>,
    /// Serving a batch (several proxies share it, see [`crate::transport::batch`]):
    /// requests go through `batch_link`, one message per round.
    batched: bool,
    /// The batch services, opened with the first batch this process serves.
    batch_link: Option<BatchLink<I, O>>,
    /// Models instantiated in the process and not yet terminated.
    live: usize,
}

/// The orchestrator's side of a process's batch services: the requests of
/// the current round, collected in one loaned message until the batch
/// flushes it, and the last reply message, read in place by each proxy.
struct BatchLink<I, O>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    endpoint: MasterBatchEndpoint<I, O>,
    outbox: Option<SampleMut<ipc::Service, Batch<Request<I>>, ()>>,
    /// Requests in `outbox`.
    count: usize,
    /// Messages sent and reply messages received.
    sent: u64,
    received: u64,
    /// The reply message `received`.
    inbox: Option<Sample<ipc::Service, Batch<Reply<O>>, ()>>,
    /// Requests in `outbox` that ask to relay ([`Request::relay`]).
    armed: usize,
    /// The vehicle's: a listener on the paired bridge process's batch-reply
    /// event (`Some`: this process's messages may relay, protocol v14).
    relay_wake: Option<ReplyWake>,
    /// The vehicle's: its last relayed message and the bridge message
    /// number reserved for it.
    relayed: Option<(u64, u64)>,
    /// The bridge's: the last message number reserved for a message the
    /// vehicle process `relay_pid` relays; waits for it or a later reply
    /// also watch that process (killed before relaying, it would leave
    /// this process waiting).
    relay_reserved: u64,
    relay_pid: u32,
}

impl<I, O> BatchLink<I, O>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    /// Adds a request to this round's message: its (message, item) place.
    fn push(&mut self, fill: impl FnOnce(&mut Request<I>)) -> Result<(u64, usize), ShmError> {
        if self.outbox.is_none() {
            self.outbox = Some(self.endpoint.loan()?);
            self.count = 0;
        }
        let n = self.count;
        let Some(message) = self.outbox.as_mut().filter(|_| n < shm::MAX_BATCH) else {
            return Err(ShmError::Protocol(format!(
                "more than {} requests to one process in a round",
                shm::MAX_BATCH
            )));
        };
        let item = &mut message.payload_mut().items[n];
        fill(item);
        self.armed += usize::from(item.relay != 0);
        self.count += 1;
        Ok((self.sent + 1, n))
    }

    /// Sends this round's message (if any) and wakes the process. `relay_to`:
    /// the bridge message number reserved for relaying it (see
    /// [`BatchPair::flush`]); without, its requests do not relay.
    fn flush(&mut self, relay_to: Option<u64>) -> Result<(), ShmError> {
        if let Some(mut message) = self.outbox.take() {
            let p = message.payload_mut();
            p.count = self.count as u32;
            self.sent += 1;
            // Modulo 2³² on the wire (see `Batch::message`).
            #[allow(clippy::cast_possible_truncation)]
            {
                p.message = self.sent as u32;
                p.relay_message = relay_to.map_or(0, |m| m as u32);
            }
            p.reserved = 0;
            if relay_to.is_none() && self.armed > 0 {
                for r in &mut p.items[..self.count] {
                    r.relay = 0;
                }
            }
            self.relayed = relay_to.map(|m| (self.sent, m)).or(self.relayed);
            self.armed = 0;
            BATCH_MESSAGES.fetch_add(1, Ordering::Relaxed);
            self.endpoint.publish(message, true)?;
        }
        Ok(())
    }
}

impl<I, O> SlaveProcess<I, O>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    /// The master's ports onto a started child whose ports exist (it
    /// answered its first configuration line).
    fn open(
        child: ChildProc,
        role: &str,
        binary: &Path,
        resources: &Rc<RefCell<RunResources>>,
        opts: &ShmOptions,
    ) -> Result<Self, SpawnError> {
        let name = child.name;
        let endpoint = {
            let res = resources.borrow();
            let node = res.node.as_ref().expect("node alive while slaves exist");
            MasterEndpoint::<I, O>::open(
                node,
                &res.run_id,
                role,
                "request",
                "reply",
                master_policy(opts),
            )
        }
        .map_err(|e| SpawnError::Failed {
            name,
            message: e.to_string(),
        })?;
        Ok(SlaveProcess {
            child,
            endpoint,
            binary: binary.to_owned(),
            resources: resources.clone(),
            batched: false,
            batch_link: None,
            live: 1,
        })
    }

    /// Sends the batch's requests collected since the last flush, waking
    /// the process once.
    pub(crate) fn flush(&mut self) -> Result<(), ShmError> {
        match self.batch_link.as_mut() {
            Some(link) => link.flush(None),
            None => Ok(()),
        }
    }

    /// Opens the batch services (once per process) and enters batch mode.
    fn enter_batch(&mut self, role: &str) -> Result<(), ShmError> {
        if self.batch_link.is_none() {
            let res = self.resources.borrow();
            let node = res.node.as_ref().expect("node alive while slaves exist");
            // A reply message comes after the process has served every run
            // of the batch: block rather than poll (the other worker's
            // processes use the core meanwhile).
            let endpoint =
                shm::open_batch_endpoint(node, &res.run_id, role, true, WaitPolicy::blocking())?;
            drop(res);
            self.batch_link = Some(BatchLink {
                endpoint,
                outbox: None,
                count: 0,
                sent: 0,
                received: 0,
                inbox: None,
                armed: 0,
                relay_wake: None,
                relayed: None,
                relay_reserved: 0,
                relay_pid: 0,
            });
        }
        self.batched = true;
        Ok(())
    }

    /// Leaves batch mode (the process goes back to serving one run).
    fn leave_batch(&mut self) {
        self.batched = false;
        if let Some(link) = self.batch_link.as_mut() {
            link.outbox = None;
            link.inbox = None;
            link.armed = 0;
        }
    }
}

impl<I, O> std::fmt::Debug for SlaveProcess<I, O>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SlaveProcess")
            .field("process", &self.child.name)
            .field("pid", &self.child.child.id())
            .finish_non_exhaustive()
    }
}

thread_local! {
    /// Idle vehicle processes of this thread (see [`ShmOptions::reuse_processes`]).
    static VEHICLE_POOL: RefCell<Vec<SlaveProcess<DeckResponse, ContactLoads>>> =
        const { RefCell::new(Vec::new()) };
    /// Idle bridge processes of this thread.
    static BRIDGE_POOL: RefCell<Vec<SlaveProcess<ContactLoads, DeckResponse>>> =
        const { RefCell::new(Vec::new()) };
}

/// The per-thread pool of idle processes of one role (implemented for the
/// vehicle's and the bridge's process types only).
pub trait Pooled: Sized {
    /// The pool of this thread.
    fn pool() -> &'static std::thread::LocalKey<RefCell<Vec<Self>>>;
}

impl Pooled for SlaveProcess<DeckResponse, ContactLoads> {
    fn pool() -> &'static std::thread::LocalKey<RefCell<Vec<Self>>> {
        &VEHICLE_POOL
    }
}

impl Pooled for SlaveProcess<ContactLoads, DeckResponse> {
    fn pool() -> &'static std::thread::LocalKey<RefCell<Vec<Self>>> {
        &BRIDGE_POOL
    }
}

/// Ends the idle pooled processes of this thread (they also end when the
/// thread does, or when this process exits: their stdin closes).
pub fn drain_pool() {
    VEHICLE_POOL.with(|p| p.borrow_mut().clear());
    BRIDGE_POOL.with(|p| p.borrow_mut().clear());
}

/// Idle pooled processes of this thread: (vehicle, bridge).
#[must_use]
pub fn pooled_processes() -> (usize, usize) {
    (
        VEHICLE_POOL.with(|p| p.borrow().len()),
        BRIDGE_POOL.with(|p| p.borrow().len()),
    )
}

/// Proxy implementing the slave contract over shared memory.
pub struct ShmSlave<
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    N,
> {
    /// `None` once terminated (the process went back to the pool or ended).
    /// Shared by the proxies of a batch, each addressing its `instance`.
    process: Option<Rc<RefCell<SlaveProcess<I, O>>>>,
    instance: u32,
    /// Batched: the (message, item) of this proxy's last request.
    batch_at: (u64, usize),
    /// Batched vehicle: the bridge message that relayed the message of this
    /// proxy's last reply (protocol v14), if it was relayed.
    batch_relayed_to: Option<u64>,
    info: N,
    seq: u64,
    /// Inputs for the next request (valid when `has_pending`): copied in
    /// place, only their valid entries.
    pending: Box<I>,
    has_pending: bool,
    /// The bridge side of a relay link: the inputs last set are bit for bit
    /// those of the step relayed to its process (`pending` not written).
    pending_is_relayed: bool,
    /// `save_state` / `restore_state` not yet sent: they travel as flags on the
    /// next request (one round trip per coupling iteration).
    pending_flags: u32,
    /// The vehicle side of a relay link: its steps may relay their outputs.
    relay_source: Option<Rc<RefCell<RelayLink<O>>>>,
    /// The bridge side: its next step may have been relayed to it.
    relay_sink: Option<Rc<RefCell<RelayLink<I>>>>,
    /// Relay fields of the next request (`relay_seq`, `relay_flags`).
    relay_next: Option<(u64, u32)>,
    /// The reply awaited is to a relayed step (see `RelayLink::wake`).
    relay_next_wait: bool,
    /// The reply awaited is the bridge's to a step relayed by this vehicle
    /// process (see `RelayLink::vehicle_pid`).
    relayed_by: Option<u32>,
    /// A `Step` request sent by `start_step` whose reply is not yet read.
    in_flight: Option<u64>,
    /// The outputs of the last reply (valid when `output_valid`), unless
    /// `output_at` says where they are read in place.
    output: O,
    /// Batched: the outputs are those of item `.1` of reply message `.0`,
    /// read in place from the batch's inbox while it holds that message
    /// (the coupler reads them right after the step; a later read after the
    /// inbox moved on asks the process again) — one copy less per reply.
    output_at: Option<(u64, usize)>,
    output_valid: bool,
    state: SlaveState,
    timeout: Duration,
    reuse: bool,
    /// The process after `Terminate`, told to exit (its stdin closed) but
    /// not yet waited for: both slaves of a run end side by side, and the
    /// run's time loop does not wait for them (reaped on drop).
    exiting: Option<SlaveProcess<I, O>>,
}

impl<I, O, N> Drop for ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    fn drop(&mut self) {
        if let Some(mut p) = self.exiting.take() {
            p.child.close();
        }
    }
}

impl<I, O, N> std::fmt::Debug for ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("ShmSlave");
        if let Some(Ok(p)) = self.process.as_ref().map(|p| p.try_borrow()) {
            d.field("process", &p.child.name)
                .field("pid", &p.child.child.id())
                .field("instance", &self.instance);
        }
        d.finish()
    }
}

impl<I, O, N> ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    O: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    N: DeserializeOwned,
    SlaveProcess<I, O>: Pooled,
{
    /// Starts a new process for `role` and instantiates it with `config`.
    fn spawn<C: Serialize>(
        name: &'static str,
        role: &str,
        binary: &Path,
        config: &C,
        resources: &Rc<RefCell<RunResources>>,
        opts: &ShmOptions,
        extra_args: &[String],
    ) -> Result<Self, SpawnError> {
        let mut proc = start_child(name, binary, resources, opts, extra_args)?;
        // The process creates its ports before it announces READY.
        let info: N = proc.instantiate(config, opts.startup_timeout)?;
        let process = SlaveProcess::open(proc, role, binary, resources, opts)?;
        Self::handshake(Rc::new(RefCell::new(process)), 0, info, opts)
    }

    /// Re-instantiates an idle pooled process of this thread with `config`,
    /// if there is one for `binary`. `Ok(None)`: none usable (start a new one).
    fn reuse<C: Serialize>(
        binary: &Path,
        config: &C,
        opts: &ShmOptions,
    ) -> Result<Option<Self>, SpawnError> {
        let idle = SlaveProcess::<I, O>::pool().with(|p| {
            let mut p = p.borrow_mut();
            let i = p.iter().position(|s| s.binary == binary)?;
            Some(p.swap_remove(i))
        });
        let Some(mut process) = idle else {
            return Ok(None);
        };
        if process.child.exit_message().is_some() {
            return Ok(None);
        }
        match process
            .child
            .instantiate::<C, N>(config, opts.startup_timeout)
        {
            Ok(info) => {
                REINSTANTIATIONS.fetch_add(1, Ordering::Relaxed);
                process.endpoint.set_policy(master_policy(opts));
                process.live = 1;
                Self::handshake(Rc::new(RefCell::new(process)), 0, info, opts).map(Some)
            }
            Err(e @ SpawnError::Build { .. }) => {
                // The model was refused; the process is fine and idle again.
                SlaveProcess::<I, O>::pool().with(|p| p.borrow_mut().push(process));
                Err(e)
            }
            // Anything else: the process is unusable (dropping it kills it).
            Err(_) => Ok(None),
        }
    }

    fn handshake(
        process: Rc<RefCell<SlaveProcess<I, O>>>,
        instance: u32,
        info: N,
        opts: &ShmOptions,
    ) -> Result<Self, SpawnError> {
        let name = process.borrow().child.name;
        let failed = |message: String| SpawnError::Failed { name, message };
        let mut slave = Self {
            process: Some(process),
            instance,
            batch_at: (0, 0),
            batch_relayed_to: None,
            info,
            seq: 0,
            pending: Box::default(),
            has_pending: false,
            pending_is_relayed: false,
            pending_flags: 0,
            relay_source: None,
            relay_sink: None,
            relay_next: None,
            relay_next_wait: false,
            relayed_by: None,
            exiting: None,
            in_flight: None,
            output: O::default(),
            output_at: None,
            output_valid: false,
            state: SlaveState::Instantiated,
            timeout: opts
                .reply_timeout
                .max(opts.startup_timeout.min(Duration::from_secs(10))),
            reuse: opts.reuse_processes,
        };
        // Protocol version and layout.
        match slave.call(Op::Hello, 0, 0) {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(failed(format!("handshake refused: {e}"))),
            Err(e) => return Err(failed(e.to_string())),
        }
        slave.timeout = opts.reply_timeout;
        Ok(slave)
    }

    /// Sends one request; returns its sequence number.
    fn send(&mut self, op: Op, current: u64, step: u64) -> Result<u64, ShmError> {
        let Some(rc) = self.process.clone() else {
            return Err(ShmError::PeerGone("the slave was terminated".into()));
        };
        let mut guard = rc.borrow_mut();
        let process = &mut *guard;
        self.seq += 1;
        let instance = self.instance;
        let seq = self.seq;
        let with_input = std::mem::take(&mut self.has_pending);
        let flags = std::mem::take(&mut self.pending_flags);
        let relay = self.relay_next.take();
        let pending = &self.pending;
        let fill = |r: &mut Request<I>| {
            r.seq = seq;
            r.instance = instance;
            r.reserved = 0;
            r.op = op as u32;
            r.flags = flags;
            r.current = current;
            r.step = step;
            let (relay_seq, relay_flags) = relay.unwrap_or((0, 0));
            r.relay = u32::from(relay.is_some());
            r.relay_seq = relay_seq;
            r.relay_flags = relay_flags;
            r.layout = Layout::of::<I, O>();
            if with_input {
                r.flags |= FLAG_INPUT;
                r.input.copy_valid_from(pending);
            }
        };
        // A batch's request joins the round's message, sent by the batch.
        let sent = match process.batch_link.as_mut().filter(|_| process.batched) {
            Some(link) => link.push(fill).map(Some),
            None => process.endpoint.send_with(fill).map(|()| None),
        };
        if let Ok(Some(at)) = sent {
            self.batch_at = at;
        }
        drop(guard);
        self.sync_sink();
        sent?;
        HANDOFFS.fetch_add(1, Ordering::Relaxed);
        Ok(seq)
    }

    /// Waits for the reply to request `seq`. Outer error: transport; inner:
    /// the slave's status.
    fn receive(&mut self, op: Op, seq: u64) -> Result<Result<StepOutcome, SlaveError>, ShmError> {
        let Some(rc) = self.process.clone() else {
            return Err(ShmError::PeerGone("the slave was terminated".into()));
        };
        if rc.borrow().batched {
            return self.receive_batched(&rc, op, seq);
        }
        self.output_at = None;
        let mut guard = rc.borrow_mut();
        let process = &mut *guard;
        let instance = self.instance;
        let child = &mut process.child;
        let output = &mut self.output;
        let before = process.endpoint.wait_counts();
        // The reply to a relayed step comes quietly, before the bridge's:
        // wait on the bridge's reply event (see `RelayLink::wake`).
        let link = self
            .relay_source
            .as_ref()
            .filter(|_| self.relay_next_wait)
            .map(|l| l.borrow());
        let wake = link.as_ref().and_then(|l| l.wake.as_ref());
        let relayed_by = self.relayed_by;
        let outcome = process.endpoint.receive_waking_on(
            wake,
            Some(self.timeout),
            || match child.exit_message() {
                Some(m) => Err(ShmError::PeerGone(m)),
                None => match relayed_by
                    .filter(|&p| p != 0)
                    .and_then(|p| process_exit(p).map(|how| (p, how)))
                {
                    Some((pid, how)) => Err(ShmError::PeerGone(format!(
                        "vehicle-proc (pid {pid}) {how} before relaying its step to {} (pid {})",
                        child.name,
                        child.child.id()
                    ))),
                    None => Ok(()),
                },
            },
            |rep: &Reply<O>| {
                if rep.seq != seq || rep.instance != instance {
                    return Err(ShmError::Protocol(format!(
                        "reply {} of instance {} to request {seq} of instance {instance}",
                        rep.seq, rep.instance
                    )));
                }
                if matches!(op, Op::Step | Op::GetOutputs) {
                    output.copy_valid_from(&rep.output);
                }
                Ok(rep.outcome())
            },
        );
        let after = process.endpoint.wait_counts();
        REPLIES_SPUN.fetch_add(after.spun - before.spun, Ordering::Relaxed);
        REPLIES_BLOCKED.fetch_add(after.blocked - before.blocked, Ordering::Relaxed);
        let outcome = match outcome {
            Ok(r) => r?,
            Err(ShmError::Timeout(t)) => {
                return Err(ShmError::PeerGone(format!(
                    "{} (pid {}) did not answer `{op:?}` within {t:?}",
                    process.child.name,
                    process.child.child.id()
                )))
            }
            Err(e) => return Err(e),
        };
        HANDOFFS.fetch_add(1, Ordering::Relaxed);
        self.output_valid = matches!(op, Op::Step | Op::GetOutputs) && outcome.is_ok();
        Ok(outcome)
    }

    /// [`ShmSlave::receive`] of a batch: the reply is item `batch_at.1` of
    /// the reply message to message `batch_at.0`.
    fn receive_batched(
        &mut self,
        rc: &Rc<RefCell<SlaveProcess<I, O>>>,
        op: Op,
        seq: u64,
    ) -> Result<Result<StepOutcome, SlaveError>, ShmError> {
        let (message, item) = self.batch_at;
        let unsent = |rc: &Rc<RefCell<SlaveProcess<I, O>>>| {
            rc.borrow()
                .batch_link
                .as_ref()
                .is_some_and(|l| l.sent < message)
        };
        if unsent(rc) {
            // The other runs of the batch add theirs first; then the batch
            // sends the message and wakes the process once for all.
            crate::transport::batch::suspend();
            // Outside a batch's coroutines `suspend` returns at once: send it
            // now. Within one, the round's end has sent it, and what the
            // outbox holds now are requests other runs pushed in this round:
            // they wait for the round's end too. (Sending them here split a
            // round into one message per run when the runs address the
            // processes out of phase — e.g. some leaving the bridge at rest —
            // and more messages in flight than the services buffer: replies
            // were lost.)
            if unsent(rc) {
                rc.borrow_mut().flush()?;
            }
        }
        let mut guard = rc.borrow_mut();
        let process = &mut *guard;
        let child = &mut process.child;
        let Some(link) = process.batch_link.as_mut() else {
            return Err(ShmError::Protocol(
                "a batched process without batch services".into(),
            ));
        };
        // This (vehicle's) message relayed: its reply came quietly, wait on
        // the bridge's reply event.
        let relayed_to = link
            .relayed
            .filter(|&(m, _)| m == message)
            .map(|(_, to)| to);
        // A (bridge's) message relayed to it, or a later one: watch the
        // relaying process as well.
        let relay_pid = (link.received < link.relay_reserved).then_some(link.relay_pid);
        while link.received < message {
            let wake = link
                .relay_wake
                .as_ref()
                .filter(|_| relayed_to.is_some() && link.received + 1 == message);
            let got = link
                .endpoint
                .receive_sample_waking_on(wake, Some(self.timeout), || {
                    if let Some(m) = child.exit_message() {
                        return Err(ShmError::PeerGone(m));
                    }
                    match relay_pid.and_then(|p| process_exit(p).map(|how| (p, how))) {
                        Some((pid, how)) => Err(ShmError::PeerGone(format!(
                            "vehicle-proc (pid {pid}) {how} before relaying its batch \
                             message to {} (pid {})",
                            child.name,
                            child.child.id()
                        ))),
                        None => Ok(()),
                    }
                });
            let sample = match got {
                Ok(s) => s,
                Err(ShmError::Timeout(t)) => {
                    return Err(ShmError::PeerGone(format!(
                        "{} (pid {}) did not answer `{op:?}` within {t:?}",
                        child.name,
                        child.child.id()
                    )))
                }
                Err(e) => return Err(e),
            };
            link.received += 1;
            if relayed_to.is_none() || link.received != message {
                // (A relayed message's reply is read off the path.)
                BATCH_MESSAGES.fetch_add(1, Ordering::Relaxed);
            }
            #[allow(clippy::cast_possible_truncation)]
            let expected = link.received as u32;
            if sample.payload().message != expected {
                return Err(ShmError::Protocol(format!(
                    "{}'s reply to the batch's message {expected} was lost (the reply to \
                     message {} came instead): more messages in flight than the batch \
                     services buffer",
                    child.name,
                    sample.payload().message
                )));
            }
            let relay_message = sample.payload().relay_message;
            #[allow(clippy::cast_possible_truncation)]
            if link.received == message && relay_message != relayed_to.map_or(0, |m| m as u32) {
                return Err(ShmError::Protocol(format!(
                    "{}'s reply to the batch's message {expected} says it relayed as \
                     message {relay_message}, the orchestrator asked for {to:?}",
                    child.name,
                    to = relayed_to,
                )));
            }
            link.inbox = Some(sample);
        }
        self.batch_relayed_to = relayed_to;
        let rep = match link.inbox.as_ref() {
            Some(s) if link.received == message && item < s.payload().count as usize => {
                &s.payload().items[item]
            }
            _ => {
                return Err(ShmError::Protocol(format!(
                    "no reply to request {seq} in the batch's reply message {message}"
                )))
            }
        };
        if rep.seq != seq || rep.instance != self.instance {
            return Err(ShmError::Protocol(format!(
                "reply {} of instance {} to request {seq} of instance {}",
                rep.seq, rep.instance, self.instance
            )));
        }
        let outcome = rep.outcome();
        self.output_at = matches!(op, Op::Step | Op::GetOutputs).then_some((message, item));
        HANDOFFS.fetch_add(1, Ordering::Relaxed);
        self.output_valid = matches!(op, Op::Step | Op::GetOutputs) && outcome.is_ok();
        Ok(outcome)
    }

    /// One request/reply round trip.
    fn call(
        &mut self,
        op: Op,
        current: u64,
        step: u64,
    ) -> Result<Result<StepOutcome, SlaveError>, ShmError> {
        let seq = self.send(op, current, step)?;
        self.receive(op, seq)
    }

    /// A transport failure ends the process (it is gone or unusable).
    fn fatal(&mut self, e: ShmError) -> SlaveError {
        if let Some(p) = self.process.take() {
            // A batch's process with it: its other runs fail on their next call.
            p.borrow_mut().child.kill();
        }
        self.sync_sink();
        SlaveError::Fatal(e.to_string())
    }

    /// Mirrors what the vehicle side of a relay link needs of this (bridge)
    /// proxy: the last sequence number, the checkpoint flags the next
    /// request carries, and whether a step may be relayed to it now.
    fn sync_sink(&self) {
        if let Some(link) = &self.relay_sink {
            let mut l = link.borrow_mut();
            l.sink_seq = self.seq;
            l.sink_flags = self.pending_flags;
            l.sink_ready = self.process.is_some()
                && self.state == SlaveState::StepMode
                && self.in_flight.is_none();
        }
    }

    /// Hands the last reply's outputs to `read`: from `output`, or in place
    /// from the batch's inbox (`output_at`); `None` when the inbox has moved
    /// on to a later message since.
    fn read_output<T>(&self, read: impl FnOnce(&O) -> T) -> Option<T> {
        let Some((message, item)) = self.output_at else {
            return Some(read(&self.output));
        };
        let process = self.process.as_ref()?.borrow();
        let link = process.batch_link.as_ref()?;
        let inbox = link.inbox.as_ref().filter(|_| link.received == message)?;
        Some(read(&inbox.payload().items[item].output))
    }

    /// The bridge's `do_step` of a step the vehicle relayed: the request is
    /// already in the bridge process; check that it is the one the
    /// orchestrator would have sent (same times, checkpoint flags and inputs)
    /// and wait for its reply.
    fn finish_relayed(
        &mut self,
        link: &Rc<RefCell<RelayLink<I>>>,
        r: RelayedStep,
        current: Ticks,
        step: Ticks,
    ) -> Result<StepOutcome, SlaveError> {
        let same = r.current == current.0
            && r.step == step.0
            && r.flags == self.pending_flags
            && self.has_pending
            && std::mem::take(&mut self.pending_is_relayed);
        self.seq = r.seq;
        if let Some(at) = r.batch_at {
            self.batch_at = at;
        }
        if !same {
            // Cannot happen with the serial scheme, which feeds the bridge
            // exactly the vehicle's outputs; fail loudly rather than go on
            // from a step with other inputs.
            return Err(self.fatal(ShmError::Protocol(
                "the step relayed by the vehicle differs from the bridge's do_step \
                 (times, checkpoint or inputs)"
                    .into(),
            )));
        }
        self.pending_flags = 0;
        self.has_pending = false;
        HANDOFFS.fetch_add(1, Ordering::Relaxed); // the vehicle → bridge hop
        self.relayed_by = Some(link.borrow().vehicle_pid);
        let received = self.receive(Op::Step, r.seq);
        self.relayed_by = None;
        let out = match received {
            Ok(out) => out,
            Err(e) => Err(self.fatal(e)),
        };
        self.sync_sink();
        out
    }

    /// Whether the vehicle failed while relaying to this (bridge) proxy's process.
    fn relay_tainted(&self) -> bool {
        self.relay_sink.as_ref().is_some_and(|l| l.borrow().tainted)
    }

    /// Whether a step relayed to this (bridge) proxy's process awaits its
    /// `do_step` call.
    fn relay_outstanding(&self) -> bool {
        self.relay_sink
            .as_ref()
            .is_some_and(|l| l.borrow().relayed.is_some())
    }

    fn call_contract(
        &mut self,
        op: Op,
        current: u64,
        step: u64,
    ) -> Result<StepOutcome, SlaveError> {
        if self.in_flight.is_some() {
            return Err(SlaveError::Fatal(format!(
                "`{op:?}` called while a step started by `start_step` is still running"
            )));
        }
        if self.relay_outstanding() {
            return Err(SlaveError::Fatal(format!(
                "`{op:?}` called while a step relayed by the vehicle awaits `do_step`"
            )));
        }
        if self.relay_tainted() {
            return Err(SlaveError::Fatal(format!(
                "`{op:?}`: the vehicle failed on a step it was relaying to this bridge, \
                 whose state is therefore unknown"
            )));
        }
        match self.call(op, current, step) {
            Ok(r) => r,
            Err(e) => Err(self.fatal(e)),
        }
    }
}

fn master_policy(opts: &ShmOptions) -> WaitPolicy {
    WaitPolicy {
        spin_max: Duration::from_micros(opts.effective_master_spin_us()),
        spin: if opts.effective_pure_spin() {
            SpinKind::Pure
        } else {
            SpinKind::Yield
        },
        ..WaitPolicy::default()
    }
}

impl<I, O, N> CoSimSlave for ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    O: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    N: DeserializeOwned,
    SlaveProcess<I, O>: Pooled,
{
    type Input = I;
    type Output = O;
    type Info = N;

    fn info(&self) -> &N {
        &self.info
    }

    fn state(&self) -> SlaveState {
        self.state
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        let r = self.call_contract(Op::EnterInitialization, start.0, 0)?;
        self.state = SlaveState::Initialization;
        Ok(r)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        let r = self.call_contract(Op::ExitInitialization, 0, 0)?;
        self.state = SlaveState::StepMode;
        self.sync_sink();
        Ok(r)
    }

    fn set_inputs(&mut self, input: &I) -> Result<(), SlaveError> {
        self.has_pending = true;
        self.output_valid = false;
        // A step relayed to this (bridge) process awaits `do_step`, which
        // sends nothing (any other call fails while it waits): only whether
        // these are the relayed inputs matters (see `finish_relayed`).
        if let Some(link) = &self.relay_sink {
            let l = link.borrow();
            if l.relayed.is_some() {
                self.pending_is_relayed = input.valid_eq(&l.input);
                return Ok(());
            }
        }
        // Sent with the next request (one round trip per coupling iteration).
        self.pending.copy_valid_from(input);
        self.pending_is_relayed = false;
        Ok(())
    }

    fn get_outputs(&mut self, output: &mut O) -> Result<(), SlaveError> {
        if self.output_valid && self.read_output(|o| output.copy_valid_from(o)).is_some() {
            return Ok(());
        }
        let _ = self.call_contract(Op::GetOutputs, 0, 0)?;
        self.read_output(|o| output.copy_valid_from(o))
            .ok_or_else(|| SlaveError::Fatal("the outputs just received are gone".into()))
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        if let Some(link) = self.relay_sink.clone() {
            let relayed = link.borrow_mut().relayed.take();
            if let Some(r) = relayed {
                return self.finish_relayed(&link, r, current, step);
            }
        }
        let Some(link) = self.relay_source.clone() else {
            return self.call_contract(Op::Step, current.0, step.0);
        };
        let relay = {
            let mut l = link.borrow_mut();
            // Only a step that starts from a checkpoint (save or restore
            // flagged) is relayed: whatever happens, the bridge can be put
            // back where the orchestrator believes it is.
            let armed = std::mem::take(&mut l.armed);
            (armed
                && l.sink_ready
                && l.relayed.is_none()
                && l.sink_flags & (FLAG_SAVE | FLAG_RESTORE) != 0)
                .then_some((l.sink_seq + 1, l.sink_flags))
        };
        let batched = self.process.as_ref().is_some_and(|p| p.borrow().batched);
        self.relay_next = relay;
        self.relay_next_wait = relay.is_some() && !batched;
        self.batch_relayed_to = None;
        let r = self.call_contract(Op::Step, current.0, step.0);
        self.relay_next = None;
        self.relay_next_wait = false;
        // A batch's message relays as a whole, or not (see `BatchPair::flush`).
        let batch_at = self.batch_relayed_to.take().map(|m| (m, self.batch_at.1));
        if let (Some(_), Err(e)) = (relay, &r) {
            // A `Discard` reply means the step failed and nothing was relayed
            // (the slave relays only after a successful step); after any
            // other failure the relayed request may be in the bridge process.
            // (A batch's process relays a placeholder for a failed step, and
            // the bridge's waits watch a vehicle process that died.)
            if !matches!(e, SlaveError::Discard(_)) && !batched {
                link.borrow_mut().tainted = true;
            }
        }
        let relayed = relay.filter(|_| !batched || batch_at.is_some());
        if let (Some((seq, flags)), Ok(_)) = (relayed, &r) {
            // The slave relayed its outputs (it does so exactly when its
            // step succeeded); this reply was read off the path.
            HANDOFFS.fetch_sub(1, Ordering::Relaxed);
            OBSERVED_REPLIES.fetch_add(1, Ordering::Relaxed);
            let mut l = link.borrow_mut();
            if self.read_output(|o| l.input.copy_valid_from(o)).is_none() {
                return Err(SlaveError::Fatal(
                    "the outputs of the step just relayed are gone".into(),
                ));
            }
            l.relayed = Some(RelayedStep {
                seq,
                flags,
                current: current.0,
                step: step.0,
                batch_at,
            });
        }
        r
    }

    fn start_step(
        &mut self,
        current: Ticks,
        step: Ticks,
    ) -> Result<Option<StepOutcome>, SlaveError> {
        if self.in_flight.is_some() {
            return Err(SlaveError::Fatal("a step is already running".into()));
        }
        if self.relay_outstanding() {
            return Err(SlaveError::Fatal(
                "`start_step` called while a step relayed by the vehicle awaits `do_step`".into(),
            ));
        }
        match self.send(Op::Step, current.0, step.0) {
            Ok(seq) => {
                self.in_flight = Some(seq);
                self.sync_sink();
                Ok(None)
            }
            Err(e) => Err(self.fatal(e)),
        }
    }

    fn finish_step(&mut self) -> Result<StepOutcome, SlaveError> {
        let Some(seq) = self.in_flight.take() else {
            return Err(SlaveError::Fatal(
                "`finish_step` without a running step".into(),
            ));
        };
        self.sync_sink();
        match self.receive(Op::Step, seq) {
            Ok(r) => r,
            Err(e) => Err(self.fatal(e)),
        }
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        // Deferred to the next request; a restore still pending goes first.
        self.pending_flags |= FLAG_SAVE;
        self.sync_sink();
        Ok(())
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.output_valid = false;
        // A restore right after a not-yet-sent save is a no-op; otherwise it
        // goes before any later save (the slave applies restore, then save).
        // Inputs are not part of the saved state, so pending inputs stay.
        if self.pending_flags & FLAG_SAVE == 0 {
            self.pending_flags |= FLAG_RESTORE;
        }
        self.sync_sink();
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        if self.process.is_none() {
            self.state = SlaveState::Terminated;
            return Ok(());
        }
        let r = self.call_contract(Op::Terminate, 0, 0).map(|_| ());
        self.state = SlaveState::Terminated;
        self.sync_sink();
        let Some(shared) = self.process.take() else {
            return r;
        };
        let mut p = match Rc::try_unwrap(shared) {
            Ok(p) => p.into_inner(),
            Err(shared) => {
                // A batch's: the batch decides what becomes of the process.
                if r.is_ok() {
                    let mut p = shared.borrow_mut();
                    p.live = p.live.saturating_sub(1);
                }
                return r;
            }
        };
        if r.is_ok() && self.reuse && p.child.exit_message().is_none() {
            // Idle now, waiting for its next configuration line.
            SlaveProcess::<I, O>::pool().with(|pool| pool.borrow_mut().push(p));
        } else {
            // End-of-file on its stdin: it exits; reaped on drop.
            p.child.stdin = None;
            self.exiting = Some(p);
        }
        r
    }
}

/// How process `pid` (a child of this process, not yet reaped) ended, if it
/// has: a zombie in `/proc` (its wait status is the stat line's last field)
/// or gone from it. Reads no status away from its owner (`Child::try_wait`
/// stays with the proxy that owns the child). `None`: running, or no `/proc`.
fn process_exit(pid: u32) -> Option<String> {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // `pid (comm) S … exit_code`: the state follows the last ')'.
        Ok(stat) => {
            let fields: Vec<&str> = stat
                .get(stat.rfind(')')? + 1..)?
                .split_whitespace()
                .collect();
            if !matches!(fields.first(), Some(&("Z" | "X" | "x"))) {
                return None;
            }
            let status: i32 = fields.last().and_then(|f| f.parse().ok()).unwrap_or(0);
            Some(if status & 0x7f != 0 {
                format!("was killed by signal {}", status & 0x7f)
            } else {
                format!("exited with code {}", (status >> 8) & 0xff)
            })
        }
        Err(_) => std::path::Path::new("/proc/self/stat")
            .exists()
            .then(|| "is gone".to_owned()),
    }
}

/// A step the vehicle process relayed to the bridge process.
#[derive(Clone, Copy, Debug)]
struct RelayedStep {
    seq: u64,
    flags: u32,
    current: u64,
    step: u64,
    /// In a batch: the bridge's (message, item) that carried it.
    batch_at: Option<(u64, usize)>,
}

/// What the vehicle and bridge proxies of one process pair share to relay
/// the vehicle's outputs straight to the bridge ([`ShmOptions::relay`],
/// [`interfaces::shm::Relay`]).
#[derive(Debug)]
struct RelayLink<T> {
    /// Set by the coupler ([`RelayArm::arm`]) for the vehicle's next `do_step`.
    armed: bool,
    /// Mirrored from the bridge proxy: its last sequence number, its pending
    /// checkpoint flags, and whether it is in step mode with nothing running.
    sink_seq: u64,
    sink_flags: u32,
    sink_ready: bool,
    /// A relayed step whose reply the bridge proxy has not read yet…
    relayed: Option<RelayedStep>,
    /// The vehicle failed (other than `Discard`) on a step it was asked to
    /// relay: the bridge process may or may not have received that step, so
    /// the bridge proxy refuses further calls and does not pool the process.
    tainted: bool,
    /// …and the inputs it carried.
    input: Box<T>,
    /// A listener on the bridge's reply event: the vehicle proxy waits on it
    /// for the vehicle's reply to a relayed step (published quietly before
    /// the relayed request; protocol v9), so the orchestrator is woken once,
    /// by the bridge's reply, or by the vehicle when its step failed. `None`
    /// in a batch (its vehicle process's batch link has one for all runs).
    wake: Option<ReplyWake>,
    /// The vehicle process: the bridge proxy waiting for the reply to a
    /// relayed step also watches it (killed after its quiet reply and before
    /// relaying, it would leave the bridge waiting for a request).
    vehicle_pid: u32,
}

/// The coupler's handle on a relay link: [`RelayArm::arm`] before the
/// vehicle's `do_step` of a serial iteration whose outputs go unchanged to
/// the bridge's next `do_step`.
#[derive(Clone)]
pub struct RelayArm(Rc<RefCell<RelayLink<ContactLoads>>>);

impl std::fmt::Debug for RelayArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RelayArm").finish_non_exhaustive()
    }
}

impl RelayArm {
    /// Lets the vehicle's next `do_step` relay its loads to the bridge.
    pub fn arm(&self) {
        self.0.borrow_mut().armed = true;
    }
}

/// The vehicle behind shared memory.
pub type ShmVehicle = ShmSlave<DeckResponse, ContactLoads, VehicleDescription>;
/// The bridge behind shared memory.
pub type ShmBridge = ShmSlave<ContactLoads, DeckResponse, BridgeDescription>;

/// Connects to both slaves for a new run: re-instantiates idle pooled
/// processes of this thread when `opts.reuse_processes` (and there are any),
/// else starts new ones. Returns the run id of the bridge's process and,
/// when the two processes were started together and `opts.relay`, the
/// relay link between them.
pub fn connect(
    vehicle: &VehicleConfig,
    bridge: &BridgeConfig,
    opts: &ShmOptions,
) -> Result<(ShmVehicle, ShmBridge, String, Option<RelayArm>), SpawnError> {
    shm::quiet_iceoryx_logs();
    let (vehicle_bin, bridge_bin) = slave_binaries(opts)?;
    let (mut v, mut b) = (None, None);
    if opts.reuse_processes {
        v = ShmVehicle::reuse(&vehicle_bin, vehicle, opts)?;
        b = ShmBridge::reuse(&bridge_bin, bridge, opts)?;
    }
    let mut resources: Option<Rc<RefCell<RunResources>>> = None;
    let mut fresh = || -> Result<Rc<RefCell<RunResources>>, SpawnError> {
        if let Some(r) = &resources {
            return Ok(r.clone());
        }
        let r = new_run_resources()?;
        resources = Some(r.clone());
        Ok(r)
    };
    let extra: Vec<String> = std::env::var("VBI_TEST_SLAVE_ARGS")
        .map(|s| s.split_whitespace().map(str::to_owned).collect())
        .unwrap_or_default();
    let mut vehicle_args = extra.clone();
    vehicle_args.extend(["--relay-to".to_owned(), "bridge".to_owned()]);
    let mut v = match v {
        Some(v) => v,
        None => ShmVehicle::spawn(
            "vehicle-proc",
            "vehicle",
            &vehicle_bin,
            vehicle,
            &fresh()?,
            opts,
            &vehicle_args,
        )?,
    };
    let mut b = match b {
        Some(b) => b,
        None => ShmBridge::spawn(
            "bridge-proc",
            "bridge",
            &bridge_bin,
            bridge,
            &fresh()?,
            opts,
            &extra,
        )?,
    };
    let run_id = b
        .process
        .as_ref()
        .map(|p| p.borrow().resources.borrow().run_id.clone())
        .unwrap_or_default();
    // Every vehicle process is started with `--relay-to bridge`: it can relay
    // to the bridge process of its own run, i.e. the one started with it.
    let paired = match (&v.process, &b.process) {
        (Some(vp), Some(bp)) => Rc::ptr_eq(&vp.borrow().resources, &bp.borrow().resources),
        _ => false,
    };
    let wake = if opts.effective_relay() && paired {
        let resources = b.process.as_ref().map(|p| p.borrow().resources.clone());
        let opened = resources.as_ref().and_then(|r| {
            let r = r.borrow();
            r.node
                .as_ref()
                .map(|node| ReplyWake::open(node, &r.run_id, "bridge"))
        });
        match opened {
            Some(Ok(w)) => Some(w),
            Some(Err(e)) => {
                tracing::warn!("no vehicle → bridge relay: {e}");
                None
            }
            None => None,
        }
    } else {
        None
    };
    let vehicle_pid = v
        .process
        .as_ref()
        .map_or(0, |p| p.borrow().child.child.id());
    let relay = wake.map(|wake| link_relay(&mut v, &mut b, Some(wake), vehicle_pid));
    Ok((v, b, run_id, relay))
}

/// Links a run's vehicle and bridge proxies for the vehicle → bridge relay
/// (`wake`: the single run's listener on the bridge's reply event; `None` in
/// a batch, whose vehicle link has one for all runs).
fn link_relay(
    v: &mut ShmVehicle,
    b: &mut ShmBridge,
    wake: Option<ReplyWake>,
    vehicle_pid: u32,
) -> RelayArm {
    let link = Rc::new(RefCell::new(RelayLink {
        armed: false,
        sink_seq: 0,
        sink_flags: 0,
        sink_ready: false,
        relayed: None,
        tainted: false,
        input: Box::default(),
        wake,
        vehicle_pid,
    }));
    v.relay_source = Some(link.clone());
    b.relay_sink = Some(link.clone());
    b.sync_sink();
    RelayArm(link)
}

/// The vehicle and bridge slave binaries `opts` names (or the defaults).
fn slave_binaries(opts: &ShmOptions) -> Result<(PathBuf, PathBuf), SpawnError> {
    Ok((
        locate(
            "vehicle-proc",
            opts.vehicle_proc.as_deref(),
            "VBI_VEHICLE_PROC",
        )?,
        locate(
            "bridge-proc",
            opts.bridge_proc.as_deref(),
            "VBI_BRIDGE_PROC",
        )?,
    ))
}

/// A new run id with its iceoryx2 node (after removing what dead runs left).
fn new_run_resources() -> Result<Rc<RefCell<RunResources>>, SpawnError> {
    let removed = cleanup_stale_runs();
    if removed > 0 {
        tracing::info!("removed {removed} stale iceoryx2 resources of dead runs");
    }
    let run_id = new_run_id();
    let node = shm::node(&run_id, "vbi").map_err(|e| SpawnError::Failed {
        name: "vbi",
        message: e.to_string(),
    })?;
    Ok(Rc::new(RefCell::new(RunResources {
        run_id,
        node: Some(node),
    })))
}

/// The process pair of a batch ([`connect_batch`]): the batch's proxies
/// share it; [`BatchPair::flush`] wakes both processes for the requests sent
/// since the last flush, [`BatchPair::finish`] returns them to this thread's
/// pool (or ends them) when the batch is done.
pub struct BatchPair {
    vehicle: Rc<RefCell<SlaveProcess<DeckResponse, ContactLoads>>>,
    bridge: Rc<RefCell<SlaveProcess<ContactLoads, DeckResponse>>>,
    /// The vehicle process relays to this bridge process ([`batch_relay_ready`]).
    relays: bool,
}

impl std::fmt::Debug for BatchPair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchPair").finish_non_exhaustive()
    }
}

impl BatchPair {
    /// Wakes both processes for the requests sent quietly since the last
    /// flush. The vehicle's message relays (protocol v14) when a request
    /// in it asks to, no request to the bridge waits in this round, and
    /// every bridge message sent was answered: the relayed message is then
    /// the bridge's next, in order.
    pub fn flush(&self) {
        let mut v = self.vehicle.borrow_mut();
        let mut b = self.bridge.borrow_mut();
        let (v_batched, b_batched) = (v.batched, b.batched);
        let (Some(vl), Some(bl)) = (v.batch_link.as_mut(), b.batch_link.as_mut()) else {
            return;
        };
        let relay = self.relays
            && v_batched
            && b_batched
            && vl.armed > 0
            && bl.outbox.is_none()
            && bl.received == bl.sent;
        let relay_to = relay.then(|| {
            bl.sent += 1;
            bl.relay_reserved = bl.sent;
            // The vehicle → bridge hop, on the path of the round in place
            // of the orchestrator's own message to the bridge.
            BATCH_MESSAGES.fetch_add(1, Ordering::Relaxed);
            bl.sent
        });
        // A failure to wake shows as the process not answering (the proxy's
        // wait ends with the process's exit or its timeout).
        let _ = vl.flush(relay_to);
        let _ = bl.flush(None);
    }

    /// The run id of the pair's shared-memory services (the bridge's).
    #[must_use]
    pub fn run_id(&self) -> String {
        self.bridge.borrow().resources.borrow().run_id.clone()
    }

    /// Whether both processes are running and every model of the batch was
    /// terminated (the processes can serve the next batch).
    #[must_use]
    pub fn healthy(&self) -> bool {
        let mut v = self.vehicle.borrow_mut();
        let mut b = self.bridge.borrow_mut();
        v.live == 0
            && b.live == 0
            && v.child.exit_message().is_none()
            && b.child.exit_message().is_none()
    }

    /// Ends the batch: healthy processes go back to this thread's pool
    /// (`reuse`), others are ended. Returns [`BatchPair::healthy`].
    pub fn finish(self, reuse: bool) -> bool {
        let healthy = self.healthy();
        fn back<I, O>(p: Rc<RefCell<SlaveProcess<I, O>>>, keep: bool)
        where
            I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
            O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
            SlaveProcess<I, O>: Pooled,
        {
            let Ok(p) = Rc::try_unwrap(p) else {
                return; // a proxy outlives the batch; it ends the process
            };
            let mut p = p.into_inner();
            if keep {
                p.leave_batch();
                SlaveProcess::<I, O>::pool().with(|pool| pool.borrow_mut().push(p));
            } else {
                p.child.close();
            }
        }
        back(self.vehicle, healthy && reuse);
        back(self.bridge, healthy && reuse);
        healthy
    }
}

/// A process of `role` for a batch: an idle pooled one of this thread
/// (`opts.reuse_processes`) or a new one, instantiated with one model per
/// configuration. Outer error: no process could serve; inner: the models.
#[allow(clippy::type_complexity)]
fn batch_process<I, O, N, C>(
    name: &'static str,
    role: &str,
    binary: &Path,
    configs: &[&C],
    resources: &mut dyn FnMut() -> Result<Rc<RefCell<RunResources>>, SpawnError>,
    opts: &ShmOptions,
    extra_args: &[String],
) -> Result<(Rc<RefCell<SlaveProcess<I, O>>>, Vec<Result<N, SpawnError>>), SpawnError>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    N: DeserializeOwned,
    C: Serialize,
    SlaveProcess<I, O>: Pooled,
{
    let idle = if opts.reuse_processes {
        SlaveProcess::<I, O>::pool().with(|p| {
            let mut p = p.borrow_mut();
            let i = p.iter().position(|s| s.binary == binary)?;
            Some(p.swap_remove(i))
        })
    } else {
        None
    };
    let idle = idle.and_then(|mut p| p.child.exit_message().is_none().then_some(p));
    let (mut process, answers) = match idle {
        Some(mut process) => {
            match process
                .child
                .instantiate_batch::<C, N>(configs, opts.startup_timeout)
            {
                Ok(answers) => {
                    REINSTANTIATIONS.fetch_add(configs.len() as u64, Ordering::Relaxed);
                    process.endpoint.set_policy(master_policy(opts));
                    (process, answers)
                }
                // Unusable (dropping it kills it): start a new one.
                Err(_) => fresh_batch_process(
                    name,
                    role,
                    binary,
                    configs,
                    resources()?,
                    opts,
                    extra_args,
                )?,
            }
        }
        None => fresh_batch_process(name, role, binary, configs, resources()?, opts, extra_args)?,
    };
    process.enter_batch(role).map_err(|e| SpawnError::Failed {
        name,
        message: e.to_string(),
    })?;
    process.live = answers.iter().filter(|a| a.is_ok()).count();
    Ok((Rc::new(RefCell::new(process)), answers))
}

#[allow(clippy::type_complexity)]
fn fresh_batch_process<I, O, N, C>(
    name: &'static str,
    role: &str,
    binary: &Path,
    configs: &[&C],
    resources: Rc<RefCell<RunResources>>,
    opts: &ShmOptions,
    extra_args: &[String],
) -> Result<(SlaveProcess<I, O>, Vec<Result<N, SpawnError>>), SpawnError>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    N: DeserializeOwned,
    C: Serialize,
{
    let mut child = start_child(name, binary, &resources, opts, extra_args)?;
    // The process opens its ports before it answers a batch line.
    let answers = child.instantiate_batch::<C, N>(configs, opts.startup_timeout)?;
    let process = SlaveProcess::open(child, role, binary, &resources, opts)?;
    Ok((process, answers))
}

/// Connects the runs `runs` (vehicle and bridge configuration each) as one
/// batch: one vehicle and one bridge process of this thread serve one model
/// per run (see [`crate::transport::batch`]; at most
/// [`interfaces::shm::MAX_BATCH`] runs), with each run's relay link when
/// the two processes were started together and `opts.relay` (a round's
/// vehicle message then relays to the bridge as a whole, see
/// [`BatchPair::flush`]). Outer error: the processes could not be
/// started; inner: that run's models.
#[allow(clippy::type_complexity)]
pub fn connect_batch(
    runs: &[(&VehicleConfig, &BridgeConfig)],
    opts: &ShmOptions,
) -> Result<
    (
        BatchPair,
        Vec<Result<(ShmVehicle, ShmBridge, Option<RelayArm>), SpawnError>>,
    ),
    SpawnError,
> {
    assert!(
        runs.len() <= shm::MAX_BATCH,
        "a batch of at most {} runs",
        shm::MAX_BATCH
    );
    shm::quiet_iceoryx_logs();
    let (vehicle_bin, bridge_bin) = slave_binaries(opts)?;
    let mut made: Option<Rc<RefCell<RunResources>>> = None;
    let mut resources = || -> Result<Rc<RefCell<RunResources>>, SpawnError> {
        if let Some(r) = &made {
            return Ok(r.clone());
        }
        let r = new_run_resources()?;
        made = Some(r.clone());
        Ok(r)
    };
    let mut extra: Vec<String> = std::env::var("VBI_TEST_SLAVE_ARGS")
        .map(|s| s.split_whitespace().map(str::to_owned).collect())
        .unwrap_or_default();
    let vehicles: Vec<&VehicleConfig> = runs.iter().map(|r| r.0).collect();
    let bridges: Vec<&BridgeConfig> = runs.iter().map(|r| r.1).collect();
    // As in `connect`: every vehicle process can relay (a pooled one may
    // serve a single run next); a batch does not ask it to.
    let mut vehicle_args = extra.clone();
    vehicle_args.extend(["--relay-to".to_owned(), "bridge".to_owned()]);
    let (vp, v_answers) = batch_process::<DeckResponse, ContactLoads, VehicleDescription, _>(
        "vehicle-proc",
        "vehicle",
        &vehicle_bin,
        &vehicles,
        &mut resources,
        opts,
        &vehicle_args,
    )?;
    let (bp, b_answers) = batch_process::<ContactLoads, DeckResponse, BridgeDescription, _>(
        "bridge-proc",
        "bridge",
        &bridge_bin,
        &bridges,
        &mut resources,
        opts,
        std::mem::take(&mut extra).as_slice(),
    )?;
    let relays = opts.effective_relay() && batch_relay_ready(&vp, &bp);
    let vehicle_pid = vp.borrow().child.child.id();
    let pair = BatchPair {
        vehicle: vp.clone(),
        bridge: bp.clone(),
        relays,
    };
    let mut out = Vec::with_capacity(runs.len());
    for (i, (va, ba)) in v_answers.into_iter().zip(b_answers).enumerate() {
        let instance = u32::try_from(i).expect("a small batch");
        let v = va.and_then(|info| ShmVehicle::handshake(vp.clone(), instance, info, opts));
        let b = ba.and_then(|info| ShmBridge::handshake(bp.clone(), instance, info, opts));
        out.push(match (v, b) {
            (Ok(mut v), Ok(mut b)) => {
                let arm = relays.then(|| link_relay(&mut v, &mut b, None, vehicle_pid));
                Ok((v, b, arm))
            }
            // The other side's model is terminated: the run cannot go on.
            (Ok(mut v), Err(e)) => {
                let _ = v.terminate();
                Err(e)
            }
            (Err(e), Ok(mut b)) => {
                let _ = b.terminate();
                Err(e)
            }
            (Err(e), Err(_)) => Err(e),
        });
    }
    Ok((pair, out))
}

/// Whether a batch's vehicle process `vp` can relay to its bridge process
/// `bp`: they were started together (the vehicle relays to the bridge of its
/// own run) and the vehicle's batch link listens on the bridge's batch-reply
/// event (opened here once per process).
fn batch_relay_ready(
    vp: &Rc<RefCell<SlaveProcess<DeckResponse, ContactLoads>>>,
    bp: &Rc<RefCell<SlaveProcess<ContactLoads, DeckResponse>>>,
) -> bool {
    let mut v = vp.borrow_mut();
    let mut b = bp.borrow_mut();
    if !Rc::ptr_eq(&v.resources, &b.resources) {
        return false;
    }
    let pid = v.child.child.id();
    let resources = v.resources.clone();
    let (Some(vl), Some(bl)) = (v.batch_link.as_mut(), b.batch_link.as_mut()) else {
        return false;
    };
    if vl.relay_wake.is_none() {
        let r = resources.borrow();
        let Some(node) = r.node.as_ref() else {
            return false;
        };
        match ReplyWake::open_batch(node, &r.run_id, "bridge") {
            Ok(w) => vl.relay_wake = Some(w),
            Err(e) => {
                tracing::warn!("no vehicle → bridge relay in this batch: {e}");
                return false;
            }
        }
    }
    bl.relay_pid = pid;
    true
}

/// The raw iceoryx2 round trip between this process and a child (a `u64`
/// ping-pong through `vehicle-proc --echo`, with the transport's wait policy
/// on both sides): `n` samples after a warm-up tenth, µs, sorted.
pub fn iceoryx_round_trips(n: usize, opts: &ShmOptions) -> Result<Vec<f64>, SpawnError> {
    echo_round_trips(n, opts, false)
}

/// The raw iceoryx2 round trip of a ring of three processes — this one,
/// `vehicle-proc --echo` and `bridge-proc --echo` — a `u64` passed on
/// orchestrator → vehicle → bridge → orchestrator, the path of a relayed
/// coupling iteration with nothing computed on it (the same wait policy as
/// the transport): `n` samples after a warm-up tenth, µs, sorted.
pub fn iceoryx_ring_round_trips(n: usize, opts: &ShmOptions) -> Result<Vec<f64>, SpawnError> {
    echo_round_trips(n, opts, true)
}

fn echo_round_trips(n: usize, opts: &ShmOptions, ring: bool) -> Result<Vec<f64>, SpawnError> {
    shm::quiet_iceoryx_logs();
    let run_id = new_run_id();
    let failed = |name, message: String| SpawnError::Failed { name, message };
    let node = shm::node(&run_id, "vbi").map_err(|e| failed("vbi", e.to_string()))?;
    let resources = RunResources {
        run_id: run_id.clone(),
        node: Some(node),
    };
    // (from, to) of each echo process: one answers, or two pass it round.
    let hops: &[(&'static str, Option<&Path>, &str, &str, &str)] = if ring {
        &[
            (
                "vehicle-proc",
                opts.vehicle_proc.as_deref(),
                "VBI_VEHICLE_PROC",
                "ping",
                shm::ECHO_RING_MIDDLE,
            ),
            (
                "bridge-proc",
                opts.bridge_proc.as_deref(),
                "VBI_BRIDGE_PROC",
                shm::ECHO_RING_MIDDLE,
                "pong",
            ),
        ]
    } else {
        &[(
            "vehicle-proc",
            opts.vehicle_proc.as_deref(),
            "VBI_VEHICLE_PROC",
            "ping",
            "pong",
        )]
    };
    let mut procs = Vec::new();
    for &(name, explicit, env, from, to) in hops {
        let binary = locate(name, explicit, env)?;
        let mut command = Command::new(&binary);
        command
            .arg("--run-id")
            .arg(&run_id)
            .arg("--echo")
            .arg("--spin-us")
            .arg(opts.effective_slave_spin_us().to_string());
        if opts.effective_pure_spin() {
            command.arg("--pure-spin");
        }
        // (Named only where they are not the defaults: a slave of an older
        // protocol still serves the ping-pong.)
        if from != "ping" {
            command.args(["--echo-from", from]);
        }
        if to != "pong" {
            command.args(["--echo-to", to]);
        }
        let mut child = command
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| failed(name, format!("cannot start {}: {e}", binary.display())))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().expect("piped stdout");
        // Owned (killed on drop) before anything else can fail.
        procs.push(ChildProc::new(
            name,
            child,
            stdin,
            std::sync::mpsc::channel().1,
        ));
        let mut ready = String::new();
        BufReader::new(stdout)
            .read_line(&mut ready)
            .map_err(|e| failed(name, e.to_string()))?;
        if !ready.starts_with("READY") {
            return Err(failed(name, format!("echo mode: {}", ready.trim())));
        }
    }
    let name = if ring { "vbi" } else { "vehicle-proc" };
    let endpoint = {
        let node = resources.node.as_ref().expect("node");
        shm::Endpoint::<u64, u64>::open(node, &run_id, "echo", "ping", "pong", master_policy(opts))
    }
    .map_err(|e| failed(name, e.to_string()))?;
    let mut times = Vec::with_capacity(n);
    let timeout = Some(opts.reply_timeout);
    for i in 0..(n + n / 10) as u64 {
        let t = Instant::now();
        endpoint
            .send_with(|p: &mut u64| *p = i)
            .map_err(|e| failed(name, e.to_string()))?;
        let v = endpoint
            .receive_with(timeout, || Ok(()), |v: &u64| *v)
            .map_err(|e| failed(name, e.to_string()))?;
        let dt = t.elapsed().as_secs_f64() * 1e6;
        if v != i {
            return Err(failed(name, format!("echo answered {v} to {i}")));
        }
        if i as usize >= n / 10 {
            times.push(dt);
        }
    }
    let _ = endpoint.send_with(|p: &mut u64| *p = shm::ECHO_STOP);
    for p in &mut procs {
        p.close();
    }
    times.sort_by(f64::total_cmp);
    Ok(times)
}
