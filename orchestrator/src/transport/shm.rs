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
use interfaces::shm::{
    self, Layout, MasterEndpoint, Op, Reply, Request, ShmError, WaitPolicy, FLAG_INPUT,
    FLAG_RESTORE, FLAG_SAVE,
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
}

impl Default for ShmOptions {
    fn default() -> Self {
        Self {
            vehicle_proc: None,
            bridge_proc: None,
            reply_timeout: Duration::from_secs(1),
            startup_timeout: Duration::from_secs(120),
        }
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
    let mut removed = 0;
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(pid) = run_pid(&name) {
                if !pid_alive(pid) && std::fs::remove_file(e.path()).is_ok() {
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
                    if !pid_alive(pid) && std::fs::remove_dir_all(e.path()).is_ok() {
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
    /// Held open: its end-of-file tells the child that the orchestrator is gone.
    stdin: Option<ChildStdin>,
}

impl ChildProc {
    fn exit_message(&mut self) -> Option<String> {
        match self.child.try_wait() {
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
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
        self.stdin = None;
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

/// Proxy implementing the slave contract over shared memory.
pub struct ShmSlave<
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    N,
> {
    endpoint: MasterEndpoint<I, O>,
    child: ChildProc,
    info: N,
    seq: u64,
    pending: Option<I>,
    /// `save_state` / `restore_state` not yet sent: they travel as flags on the
    /// next request (one round trip per coupling iteration).
    pending_flags: u32,
    output: O,
    output_valid: bool,
    state: SlaveState,
    timeout: Duration,
    _resources: Rc<RefCell<RunResources>>,
}

impl<I, O, N> std::fmt::Debug for ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmSlave")
            .field("process", &self.child.name)
            .field("pid", &self.child.child.id())
            .finish()
    }
}

impl<I, O, N> ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    O: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    N: DeserializeOwned,
{
    fn spawn<C: Serialize>(
        name: &'static str,
        role: &str,
        binary: &Path,
        config: &C,
        resources: &Rc<RefCell<RunResources>>,
        opts: &ShmOptions,
        extra_args: &[String],
    ) -> Result<Self, SpawnError> {
        let failed = |message: String| SpawnError::Failed { name, message };
        let run_id = resources.borrow().run_id.clone();
        let mut child = Command::new(binary)
            .arg("--run-id")
            .arg(&run_id)
            .args(extra_args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| failed(format!("cannot start {}: {e}", binary.display())))?;
        let mut stdin = child.stdin.take().expect("piped stdin");
        let stdout = child.stdout.take().expect("piped stdout");
        forward_stderr(name, child.stderr.take().expect("piped stderr"));
        let mut proc = ChildProc {
            name,
            child,
            stdin: None,
        };
        let line = serde_json::to_string(config).expect("config serialises");
        if let Err(e) = writeln!(stdin, "{line}").and_then(|()| stdin.flush()) {
            proc.kill();
            return Err(failed(format!("sending configuration: {e}")));
        }
        proc.stdin = Some(stdin);
        // READY line, read on a helper thread so that the wait is bounded.
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut first = String::new();
            let _ = BufReader::new(stdout).read_line(&mut first);
            let _ = tx.send(first);
        });
        let started = Instant::now();
        let ready = loop {
            match rx.recv_timeout(Duration::from_millis(20)) {
                Ok(l) => break l,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Some(m) = proc.exit_message() {
                        return Err(failed(format!("{m} before it was ready")));
                    }
                    if started.elapsed() > opts.startup_timeout {
                        proc.kill();
                        return Err(failed(format!(
                            "not ready within {:?}",
                            opts.startup_timeout
                        )));
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    proc.kill();
                    return Err(failed("closed its output before it was ready".into()));
                }
            }
        };
        let ready = ready.trim_end();
        let info: N = if let Some(json) = ready.strip_prefix("READY ") {
            match serde_json::from_str(json) {
                Ok(i) => i,
                Err(e) => {
                    proc.kill();
                    return Err(failed(format!("unreadable READY line: {e}")));
                }
            }
        } else {
            let msg = ready.strip_prefix("FAILED ").unwrap_or(ready).to_owned();
            proc.kill();
            if let Ok(failure) = serde_json::from_str::<BuildFailure>(&msg) {
                return Err(SpawnError::Build { name, failure });
            }
            return Err(failed(if msg.is_empty() {
                "exited before it was ready".into()
            } else {
                msg
            }));
        };
        let endpoint = {
            let res = resources.borrow();
            let node = res.node.as_ref().expect("node alive while slaves exist");
            MasterEndpoint::<I, O>::open(
                node,
                &run_id,
                role,
                "request",
                "reply",
                WaitPolicy::default(),
            )
        };
        let endpoint = match endpoint {
            Ok(e) => e,
            Err(e) => {
                proc.kill();
                return Err(failed(e.to_string()));
            }
        };
        let mut slave = Self {
            endpoint,
            child: proc,
            info,
            seq: 0,
            pending: None,
            pending_flags: 0,
            output: O::default(),
            output_valid: false,
            state: SlaveState::Instantiated,
            timeout: opts
                .reply_timeout
                .max(opts.startup_timeout.min(Duration::from_secs(10))),
            _resources: resources.clone(),
        };
        // Handshake: protocol version and layout.
        let reply = slave
            .call(Op::Hello, 0, 0)
            .map_err(|e| failed(e.to_string()));
        let reply = match reply {
            Ok(r) => r,
            Err(e) => {
                slave.child.kill();
                return Err(e);
            }
        };
        if let Err(e) = reply {
            slave.child.kill();
            return Err(failed(format!("handshake refused: {e}")));
        }
        slave.timeout = opts.reply_timeout;
        Ok(slave)
    }

    /// One request/reply round trip. Outer error: transport; inner: the slave's status.
    fn call(
        &mut self,
        op: Op,
        current: u64,
        step: u64,
    ) -> Result<Result<StepOutcome, SlaveError>, ShmError> {
        self.seq += 1;
        let seq = self.seq;
        let pending = self.pending.take();
        let flags = std::mem::take(&mut self.pending_flags);
        self.endpoint.send_with(|r: &mut Request<I>| {
            r.seq = seq;
            r.op = op as u32;
            r.flags = flags;
            r.current = current;
            r.step = step;
            r.layout = Layout::of::<I, O>();
            if let Some(input) = &pending {
                r.flags |= FLAG_INPUT;
                r.input.copy_valid_from(input);
            }
        })?;
        let child = &mut self.child;
        let output = &mut self.output;
        let outcome = self.endpoint.receive_with(
            Some(self.timeout),
            || match child.exit_message() {
                Some(m) => Err(ShmError::PeerGone(m)),
                None => Ok(()),
            },
            |rep: &Reply<O>| {
                if rep.seq != seq {
                    return Err(ShmError::Protocol(format!(
                        "reply {} to request {seq}",
                        rep.seq
                    )));
                }
                if matches!(op, Op::Step | Op::GetOutputs) {
                    output.copy_valid_from(&rep.output);
                }
                Ok(rep.outcome())
            },
        );
        let outcome = match outcome {
            Ok(r) => r?,
            Err(ShmError::Timeout(t)) => {
                return Err(ShmError::PeerGone(format!(
                    "{} (pid {}) did not answer `{op:?}` within {t:?}",
                    self.child.name,
                    self.child.child.id()
                )))
            }
            Err(e) => return Err(e),
        };
        self.output_valid = matches!(op, Op::Step | Op::GetOutputs) && outcome.is_ok();
        Ok(outcome)
    }

    fn call_contract(
        &mut self,
        op: Op,
        current: u64,
        step: u64,
    ) -> Result<StepOutcome, SlaveError> {
        match self.call(op, current, step) {
            Ok(r) => r,
            Err(e) => {
                // The process is gone or unusable: make sure it is.
                self.child.kill();
                Err(SlaveError::Fatal(e.to_string()))
            }
        }
    }
}

impl<I, O, N> CoSimSlave for ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    O: ZeroCopySend + std::fmt::Debug + InterfaceData + Default + 'static,
    N: DeserializeOwned,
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
        Ok(r)
    }

    fn set_inputs(&mut self, input: &I) -> Result<(), SlaveError> {
        // Sent with the next request (one round trip per coupling iteration).
        self.pending = Some(*input);
        self.output_valid = false;
        Ok(())
    }

    fn get_outputs(&mut self, output: &mut O) -> Result<(), SlaveError> {
        if !self.output_valid {
            let _ = self.call_contract(Op::GetOutputs, 0, 0)?;
        }
        output.copy_valid_from(&self.output);
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.call_contract(Op::Step, current.0, step.0)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        // Deferred to the next request; a restore still pending goes first.
        self.pending_flags |= FLAG_SAVE;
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
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        let r = self.call_contract(Op::Terminate, 0, 0).map(|_| ());
        self.state = SlaveState::Terminated;
        // Give the child a moment to exit by itself, then make sure.
        let until = Instant::now() + Duration::from_millis(500);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.child.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        self.child.kill();
        r
    }
}

impl<I, O, N> Drop for ShmSlave<I, O, N>
where
    I: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    O: ZeroCopySend + std::fmt::Debug + Copy + 'static,
{
    fn drop(&mut self) {
        self.child.kill();
    }
}

/// The vehicle behind shared memory.
pub type ShmVehicle = ShmSlave<DeckResponse, ContactLoads, VehicleDescription>;
/// The bridge behind shared memory.
pub type ShmBridge = ShmSlave<ContactLoads, DeckResponse, BridgeDescription>;

/// Starts both slave processes for a new run and connects to them.
pub fn connect(
    vehicle: &VehicleConfig,
    bridge: &BridgeConfig,
    opts: &ShmOptions,
) -> Result<(ShmVehicle, ShmBridge, String), SpawnError> {
    shm::quiet_iceoryx_logs();
    let removed = cleanup_stale_runs();
    if removed > 0 {
        tracing::info!("removed {removed} stale iceoryx2 resources of dead runs");
    }
    let vehicle_bin = locate(
        "vehicle-proc",
        opts.vehicle_proc.as_deref(),
        "VBI_VEHICLE_PROC",
    )?;
    let bridge_bin = locate(
        "bridge-proc",
        opts.bridge_proc.as_deref(),
        "VBI_BRIDGE_PROC",
    )?;
    let run_id = new_run_id();
    let node = shm::node(&run_id, "vbi").map_err(|e| SpawnError::Failed {
        name: "vbi",
        message: e.to_string(),
    })?;
    let resources = Rc::new(RefCell::new(RunResources {
        run_id: run_id.clone(),
        node: Some(node),
    }));
    let extra: Vec<String> = std::env::var("VBI_TEST_SLAVE_ARGS")
        .map(|s| s.split_whitespace().map(str::to_owned).collect())
        .unwrap_or_default();
    let v = ShmVehicle::spawn(
        "vehicle-proc",
        "vehicle",
        &vehicle_bin,
        vehicle,
        &resources,
        opts,
        &extra,
    )?;
    let b = ShmBridge::spawn(
        "bridge-proc",
        "bridge",
        &bridge_bin,
        bridge,
        &resources,
        opts,
        &extra,
    )?;
    Ok((v, b, run_id))
}
