//! The shared-memory wire protocol between the orchestrator and a slave process.
//!
//! A slave process (`vehicle-proc`, `bridge-proc`, or a third-party process that
//! links this crate) is started by the orchestrator with
//! `--run-id ID --role vehicle|bridge` and:
//!
//! 1. reads **one line of JSON** from stdin: its configuration
//!    ([`crate::VehicleConfig`] or [`crate::BridgeConfig`]: the raw scenario
//!    tables its partition owns, plus the run's kinematics);
//! 2. instantiates its model, creates its iceoryx2 ports (see [`SlaveEndpoint`])
//!    and prints **one line** `READY <description-json>` on stdout
//!    ([`crate::VehicleDescription`] / [`crate::BridgeDescription`]), or
//!    `FAILED <failure-json>` ([`crate::BuildFailure`]) and exits non-zero;
//! 3. serves [`Request`]s until [`Op::Terminate`], replying to each with one
//!    [`Reply`];
//! 4. keeps reading stdin: end-of-file means the orchestrator is gone, and the
//!    process exits on its own (parent-death detection without signals).
//!
//! Started with `--describe` instead, it reads the configuration, prints one
//! line `DESCRIPTION <description-json>` (what it would say after
//! instantiation, without the expensive parts; see [`crate::slave`]) or
//! `FAILED <failure-json>`, and exits: the orchestrator checks a scenario
//! against a swapped-in slave process this way before a run.
//!
//! ## Services (iceoryx2, publish–subscribe + events)
//!
//! For run `ID` and role `R` four services exist, all created by the slave:
//! `vbi/ID/R/request` (orchestrator → slave, payload [`Request<I>`]),
//! `vbi/ID/R/reply` (slave → orchestrator, payload [`Reply<O>`]), and the event
//! services `vbi/ID/R/request-event`, `vbi/ID/R/reply-event`, notified after each
//! send. The receiver spins briefly on its subscriber (a coupling exchange is a
//! few µs) and then blocks on the event listener, so idle processes do not burn
//! a core. Each run uses its own iceoryx2 prefix and root directory
//! ([`iceoryx_config`]), so runs side by side never see each other.
//!
//! Payloads are fixed-size `#[repr(C)]` structs ([`Request`], [`Reply`]) written
//! directly into loaned shared-memory samples and read in place: no
//! serialisation on the per-step path.
//!
//! ## Operations ([`Op`])
//!
//! `Hello` (layout check: [`Layout`] must be equal on both sides, else the
//! slave answers `Fatal` and the orchestrator refuses), `EnterInitialization`
//! (`current` = start tick), `ExitInitialization`, `GetOutputs`, `Step`
//! (`do_step(current, step)` then `get_outputs`), `SaveState`, `RestoreState`,
//! `Terminate`. Any request may also carry, as flags, a `restore_state`, a
//! `save_state` and inputs (`set_inputs`) that the slave applies in that order
//! before the operation — so a coupling iteration (restore or checkpoint,
//! `set_inputs`, `do_step`, `get_outputs`) is one round trip. Every reply
//! carries a [`Status`] and, for non-`Ok` status, a UTF-8 message; an error of
//! a flagged call is reported in place of the operation's.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::data::{ContactLoads, DeckResponse, InterfaceData, MAX_CONTACTS, MAX_MONITORS};
use crate::slave::{BuildFailure, CoSimSlave, SlaveError, StepOutcome};
use crate::time::Ticks;

/// Version of this wire protocol; bumped on any change of the payload layout or semantics.
pub const PROTOCOL_VERSION: u32 = 5;

/// [`Request::flags`] bit: the request carries inputs to set first.
pub const FLAG_INPUT: u32 = 1;
/// [`Request::flags`] bit: `save_state()` before the operation.
pub const FLAG_SAVE: u32 = 2;
/// [`Request::flags`] bit: `restore_state()` before the operation.
pub const FLAG_RESTORE: u32 = 4;

/// Capacity of the status message in a [`Reply`], bytes.
pub const MESSAGE_CAPACITY: usize = 480;

/// Request operations.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    /// Protocol and layout check.
    Hello = 1,
    /// `enter_initialization_mode(current)`.
    EnterInitialization = 2,
    /// `exit_initialization_mode()`.
    ExitInitialization = 3,
    /// `get_outputs()`.
    GetOutputs = 4,
    /// `do_step(current, step)`, then `get_outputs()`.
    Step = 5,
    /// `save_state()`.
    SaveState = 6,
    /// `restore_state()`.
    RestoreState = 7,
    /// `terminate()`; the slave exits after replying.
    Terminate = 8,
}

impl Op {
    fn from_u32(v: u32) -> Option<Op> {
        Some(match v {
            1 => Op::Hello,
            2 => Op::EnterInitialization,
            3 => Op::ExitInitialization,
            4 => Op::GetOutputs,
            5 => Op::Step,
            6 => Op::SaveState,
            7 => Op::RestoreState,
            8 => Op::Terminate,
            _ => return None,
        })
    }
}

/// Reply status (mirrors the contract's result kinds).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// OK.
    Ok = 0,
    /// OK with a warning message.
    Warning = 1,
    /// Step rejected, slave unchanged, may retry (FMI Discard).
    Discard = 2,
    /// Unrecoverable.
    Fatal = 3,
}

/// Sizes both sides must agree on.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
pub struct Layout {
    /// [`PROTOCOL_VERSION`].
    pub protocol_version: u32,
    /// [`MAX_CONTACTS`].
    pub max_contacts: u32,
    /// [`MAX_MONITORS`].
    pub max_monitors: u32,
    /// `size_of::<ContactLoads>()`.
    pub contact_loads_size: u32,
    /// `size_of::<DeckResponse>()`.
    pub deck_response_size: u32,
    /// `size_of::<Request<I>>()` of the role.
    pub request_size: u32,
    /// `size_of::<Reply<O>>()` of the role.
    pub reply_size: u32,
    /// Padding; zero.
    pub reserved: u32,
}

impl Layout {
    /// The layout this build speaks for a role with input `I` and output `O`.
    #[must_use]
    pub fn of<I: ZeroCopySend, O: ZeroCopySend>() -> Layout {
        Layout {
            protocol_version: PROTOCOL_VERSION,
            max_contacts: MAX_CONTACTS as u32,
            max_monitors: MAX_MONITORS as u32,
            contact_loads_size: std::mem::size_of::<ContactLoads>() as u32,
            deck_response_size: std::mem::size_of::<DeckResponse>() as u32,
            request_size: std::mem::size_of::<Request<I>>() as u32,
            reply_size: std::mem::size_of::<Reply<O>>() as u32,
            reserved: 0,
        }
    }
}

/// Orchestrator → slave.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
pub struct Request<I: ZeroCopySend> {
    /// Sequence number; the reply echoes it.
    pub seq: u64,
    /// [`Op`] as `u32`.
    pub op: u32,
    /// Calls applied before the operation, in this order: [`FLAG_RESTORE`]
    /// (`restore_state`), [`FLAG_SAVE`] (`save_state`), [`FLAG_INPUT`]
    /// (`set_inputs(input)`).
    pub flags: u32,
    /// `current` tick (EnterInitialization, Step).
    pub current: u64,
    /// `step` ticks (Step).
    pub step: u64,
    /// The sender's layout (Hello).
    pub layout: Layout,
    /// Inputs, applied first when `flags & FLAG_INPUT`.
    pub input: I,
}

/// Slave → orchestrator.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
pub struct Reply<O: ZeroCopySend> {
    /// Sequence number of the request answered.
    pub seq: u64,
    /// [`Status`] as `u32`.
    pub status: u32,
    /// Valid bytes in `message`.
    pub message_len: u32,
    /// The slave's layout (Hello).
    pub layout: Layout,
    /// UTF-8 message for non-OK status.
    pub message: [u8; MESSAGE_CAPACITY],
    /// Outputs after the operation (GetOutputs, Step).
    pub output: O,
}

impl<O: ZeroCopySend> Reply<O> {
    /// The status message.
    #[must_use]
    pub fn message(&self) -> String {
        let n = (self.message_len as usize).min(MESSAGE_CAPACITY);
        String::from_utf8_lossy(&self.message[..n]).into_owned()
    }

    /// Converts the status to the contract's result.
    pub fn outcome(&self) -> Result<StepOutcome, SlaveError> {
        match self.status {
            0 => Ok(StepOutcome::Ok),
            1 => Ok(StepOutcome::Warning(self.message())),
            2 => Err(SlaveError::Discard(self.message())),
            _ => Err(SlaveError::Fatal(self.message())),
        }
    }
}

unsafe impl ZeroCopySend for ContactLoads {}
unsafe impl ZeroCopySend for DeckResponse {}

/// Transport failure.
#[derive(thiserror::Error, Debug)]
pub enum ShmError {
    /// iceoryx2 could not create or open something.
    #[error("iceoryx2: {0}")]
    Iceoryx(String),
    /// No reply in time.
    #[error("no reply within {0:?}")]
    Timeout(Duration),
    /// The peer is gone.
    #[error("peer gone: {0}")]
    PeerGone(String),
    /// Protocol violation.
    #[error("protocol: {0}")]
    Protocol(String),
}

fn iox<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> ShmError + '_ {
    move |e| ShmError::Iceoryx(format!("{what}: {e:?}"))
}

/// Run identifiers are short, file-name safe tokens (`[A-Za-z0-9]`), e.g. `vbi12345x3`.
#[must_use]
pub fn valid_run_id(run_id: &str) -> bool {
    !run_id.is_empty() && run_id.len() <= 40 && run_id.bytes().all(|b| b.is_ascii_alphanumeric())
}

/// Prefix of every shared-memory file of a run (`/dev/shm/<prefix>…`).
#[must_use]
pub fn shm_prefix(run_id: &str) -> String {
    format!("{run_id}_")
}

/// Root directory of a run's iceoryx2 management files.
#[must_use]
pub fn root_dir(run_id: &str) -> std::path::PathBuf {
    std::env::temp_dir().join("vbi-iceoryx2").join(run_id)
}

/// The iceoryx2 configuration of one run: its own file prefix and root directory.
pub fn iceoryx_config(run_id: &str) -> Result<Config, ShmError> {
    if !valid_run_id(run_id) {
        return Err(ShmError::Protocol(format!("invalid run id `{run_id}`")));
    }
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(shm_prefix(run_id).as_bytes()).map_err(iox("prefix"))?;
    let mut root = root_dir(run_id).to_string_lossy().into_owned();
    root.push('/');
    cfg.global
        .set_root_path(&Path::new(root.as_bytes()).map_err(iox("root path"))?);
    Ok(cfg)
}

/// Silences iceoryx2's own logging below errors (vbi logs what matters).
pub fn quiet_iceoryx_logs() {
    set_log_level(LogLevel::Error);
}

/// Creates the node of one process of a run.
pub fn node(run_id: &str, name: &str) -> Result<Node<ipc::Service>, ShmError> {
    let cfg = iceoryx_config(run_id)?;
    NodeBuilder::new()
        .config(&cfg)
        .name(&NodeName::new(name).map_err(iox("node name"))?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(iox("node"))
}

fn service_name(run_id: &str, role: &str, kind: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(&format!("vbi/{run_id}/{role}/{kind}")).map_err(iox("service name"))
}

/// How a receiver waits: spin on the subscriber for `spin`, then block on the
/// event listener in slices of `slice` (calling a liveness check between slices).
#[derive(Clone, Copy, Debug)]
pub struct WaitPolicy {
    /// Busy-poll time before blocking.
    pub spin: Duration,
    /// Blocking slice between liveness checks.
    pub slice: Duration,
}

impl Default for WaitPolicy {
    fn default() -> Self {
        Self {
            spin: Duration::from_micros(200),
            slice: Duration::from_millis(20),
        }
    }
}

/// One direction pair of ports: publish `S`, subscribe `R`, with their events.
pub struct Endpoint<
    S: ZeroCopySend + std::fmt::Debug + 'static,
    R: ZeroCopySend + std::fmt::Debug + 'static,
> {
    publisher: Publisher<ipc::Service, S, ()>,
    subscriber: Subscriber<ipc::Service, R, ()>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    policy: WaitPolicy,
}

impl<S: ZeroCopySend + std::fmt::Debug + 'static, R: ZeroCopySend + std::fmt::Debug + 'static>
    std::fmt::Debug for Endpoint<S, R>
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Endpoint")
            .field("policy", &self.policy)
            .finish_non_exhaustive()
    }
}

impl<S: ZeroCopySend + std::fmt::Debug + 'static, R: ZeroCopySend + std::fmt::Debug + 'static>
    Endpoint<S, R>
{
    /// Opens (or creates) the ports of `role` in run `run_id`: publishing on
    /// `send_kind`, subscribing to `recv_kind`.
    pub fn open(
        node: &Node<ipc::Service>,
        run_id: &str,
        role: &str,
        send_kind: &str,
        recv_kind: &str,
        policy: WaitPolicy,
    ) -> Result<Self, ShmError> {
        let tx = node
            .service_builder(&service_name(run_id, role, send_kind)?)
            .publish_subscribe::<S>()
            .max_publishers(1)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(iox(send_kind))?;
        let rx = node
            .service_builder(&service_name(run_id, role, recv_kind)?)
            .publish_subscribe::<R>()
            .max_publishers(1)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(iox(recv_kind))?;
        let tx_ev = node
            .service_builder(&service_name(run_id, role, &format!("{send_kind}-event"))?)
            .event()
            .open_or_create()
            .map_err(iox("event"))?;
        let rx_ev = node
            .service_builder(&service_name(run_id, role, &format!("{recv_kind}-event"))?)
            .event()
            .open_or_create()
            .map_err(iox("event"))?;
        Ok(Self {
            publisher: tx.publisher_builder().create().map_err(iox("publisher"))?,
            subscriber: rx
                .subscriber_builder()
                .create()
                .map_err(iox("subscriber"))?,
            notifier: tx_ev.notifier_builder().create().map_err(iox("notifier"))?,
            listener: rx_ev.listener_builder().create().map_err(iox("listener"))?,
            policy,
        })
    }

    /// Loans a sample, lets `fill` write it in place (only what it writes is
    /// meaningful; see [`crate::InterfaceData`]), sends it and notifies the peer.
    pub fn send_with(&self, fill: impl FnOnce(&mut S)) -> Result<(), ShmError> {
        let sample = self.publisher.loan_uninit().map_err(iox("loan"))?;
        // SAFETY: the chunk is mmap'd shared memory, whose bytes are always
        // initialised (zero pages from the kernel or an earlier payload), and
        // every payload of this protocol is plain old data of integers and
        // floats, for which every bit pattern is a valid value.
        let mut sample = unsafe { sample.assume_init() };
        fill(sample.payload_mut());
        sample.send().map_err(iox("send"))?;
        self.notifier.notify().map_err(iox("notify"))?;
        Ok(())
    }

    /// Waits for the next message and hands it to `read` in place. `alive` is
    /// called between blocking slices and may abort the wait; `timeout` bounds
    /// the whole wait.
    pub fn receive_with<T>(
        &self,
        timeout: Option<Duration>,
        mut alive: impl FnMut() -> Result<(), ShmError>,
        read: impl FnOnce(&R) -> T,
    ) -> Result<T, ShmError> {
        let start = Instant::now();
        loop {
            if let Some(sample) = self.subscriber.receive().map_err(iox("receive"))? {
                return Ok(read(sample.payload()));
            }
            let waited = start.elapsed();
            if waited < self.policy.spin {
                // Yield rather than spin: three processes share two cores, and
                // the peer we wait for may need this one.
                std::thread::yield_now();
                continue;
            }
            if let Some(t) = timeout {
                if waited >= t {
                    return Err(ShmError::Timeout(t));
                }
            }
            alive()?;
            self.listener
                .timed_wait(|_| {}, self.policy.slice)
                .map_err(iox("wait"))?;
        }
    }
}

/// The slave side: subscribes to requests, publishes replies.
pub type SlaveEndpoint<I, O> = Endpoint<Reply<O>, Request<I>>;
/// The orchestrator side: publishes requests, subscribes to replies.
pub type MasterEndpoint<I, O> = Endpoint<Request<I>, Reply<O>>;

fn write_status<O: ZeroCopySend>(r: &mut Reply<O>, status: Status, message: &str) {
    r.status = status as u32;
    let bytes = message.as_bytes();
    let mut n = bytes.len().min(MESSAGE_CAPACITY);
    while !message.is_char_boundary(n) {
        n -= 1;
    }
    r.message[..n].copy_from_slice(&bytes[..n]);
    r.message_len = n as u32;
}

fn write_result<O: ZeroCopySend>(r: &mut Reply<O>, res: Result<StepOutcome, SlaveError>) {
    match res {
        Ok(StepOutcome::Ok) => r.status = Status::Ok as u32,
        Ok(StepOutcome::Warning(w)) => write_status(r, Status::Warning, &w),
        Err(SlaveError::Discard(m)) => write_status(r, Status::Discard, &m),
        // The receiver rebuilds `SlaveError::Fatal(message)`: its own text
        // ("fatal: …") is not repeated in the message.
        Err(SlaveError::Fatal(m)) => write_status(r, Status::Fatal, &m),
        Err(e) => write_status(r, Status::Fatal, &e.to_string()),
    }
}

/// Serves `slave` over `endpoint` until `Terminate` or until the orchestrator
/// is gone (`parent_alive` cleared by the stdin watcher).
pub fn serve<S>(
    slave: &mut S,
    endpoint: &SlaveEndpoint<S::Input, S::Output>,
    parent_alive: &Arc<AtomicBool>,
    layout_override: Option<Layout>,
) -> Result<(), ShmError>
where
    S: CoSimSlave,
    S::Input: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    S::Output: ZeroCopySend + std::fmt::Debug + InterfaceData + 'static,
{
    let layout = layout_override.unwrap_or_else(Layout::of::<S::Input, S::Output>);
    let alive = || {
        if parent_alive.load(Ordering::Relaxed) {
            Ok(())
        } else {
            Err(ShmError::PeerGone(
                "orchestrator closed the control pipe".into(),
            ))
        }
    };
    loop {
        let mut terminate = false;
        // The reply is built while the request sample is still borrowed, so
        // inputs are read in place and outputs written in place.
        let result = endpoint.receive_with(None, alive, |req: &Request<S::Input>| {
            endpoint.send_with(|rep: &mut Reply<S::Output>| {
                rep.seq = req.seq;
                rep.layout = layout;
                let Some(op) = Op::from_u32(req.op) else {
                    write_status(rep, Status::Fatal, &format!("unknown op {}", req.op));
                    return;
                };
                if op != Op::Hello {
                    let pre = (|| {
                        if req.flags & FLAG_RESTORE != 0 {
                            slave.restore_state()?;
                        }
                        if req.flags & FLAG_SAVE != 0 {
                            slave.save_state()?;
                        }
                        if req.flags & FLAG_INPUT != 0 {
                            slave.set_inputs(&req.input)?;
                        }
                        Ok(())
                    })();
                    if let Err(e) = pre {
                        write_result(rep, Err(e));
                        return;
                    }
                }
                match op {
                    Op::Hello => {
                        if req.layout != layout {
                            write_status(
                                rep,
                                Status::Fatal,
                                &format!(
                                    "layout mismatch: orchestrator {:?}, slave {:?}",
                                    req.layout, layout
                                ),
                            );
                        }
                    }
                    Op::EnterInitialization => {
                        write_result(rep, slave.enter_initialization_mode(Ticks(req.current)))
                    }
                    Op::ExitInitialization => write_result(rep, slave.exit_initialization_mode()),
                    Op::GetOutputs => {
                        let r = slave.get_outputs(&mut rep.output).map(|()| StepOutcome::Ok);
                        write_result(rep, r);
                    }
                    Op::Step => {
                        let r =
                            slave
                                .do_step(Ticks(req.current), Ticks(req.step))
                                .and_then(|out| {
                                    slave.get_outputs(&mut rep.output)?;
                                    Ok(out)
                                });
                        write_result(rep, r);
                    }
                    Op::SaveState => {
                        write_result(rep, slave.save_state().map(|()| StepOutcome::Ok))
                    }
                    Op::RestoreState => {
                        write_result(rep, slave.restore_state().map(|()| StepOutcome::Ok))
                    }
                    Op::Terminate => {
                        write_result(rep, slave.terminate().map(|()| StepOutcome::Ok));
                        terminate = true;
                    }
                }
            })
        });
        result??;
        if terminate {
            return Ok(());
        }
    }
}

/// Watches stdin on a thread: clears the returned flag at end-of-file (the
/// orchestrator died or closed the pipe). Returns the first line (the config).
pub fn read_config_and_watch_parent() -> std::io::Result<(String, Arc<AtomicBool>)> {
    use std::io::BufRead;
    let mut line = String::new();
    let stdin = std::io::stdin();
    stdin.lock().read_line(&mut line)?;
    if line.trim().is_empty() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            "no configuration line on stdin",
        ));
    }
    let alive = Arc::new(AtomicBool::new(true));
    let flag = alive.clone();
    std::thread::spawn(move || {
        let mut sink = String::new();
        let stdin = std::io::stdin();
        let mut lock = stdin.lock();
        loop {
            sink.clear();
            match lock.read_line(&mut sink) {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
        }
        flag.store(false, Ordering::Relaxed);
        // A slave blocked in computation still notices via its wait slices; one
        // that never waits again (stuck) is ended here after a grace period.
        std::thread::sleep(Duration::from_secs(2));
        std::process::exit(3);
    });
    Ok((line, alive))
}

/// Command-line options every slave process accepts.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SlaveArgs {
    /// `--run-id ID`.
    pub run_id: String,
    /// `--describe`: print the model description for the configuration on
    /// stdin and exit (no ports, no run id).
    pub describe: bool,
    /// `--protocol-version N` (testing only: claim another protocol version).
    pub protocol_version: Option<u32>,
}

impl SlaveArgs {
    /// Parses `--run-id ID [--protocol-version N]` or `--describe`.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self, String> {
        let mut out = SlaveArgs::default();
        let mut it = args.into_iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--run-id" => out.run_id = it.next().ok_or("--run-id needs a value")?,
                "--describe" => out.describe = true,
                "--protocol-version" => {
                    let v = it.next().ok_or("--protocol-version needs a value")?;
                    out.protocol_version = Some(
                        v.parse()
                            .map_err(|_| format!("bad --protocol-version `{v}`"))?,
                    );
                }
                "--help" | "-h" => {
                    return Err(
                        "usage: <slave> --run-id ID | --describe   (started by `vbi`; \
                                reads its JSON configuration from stdin, see interfaces::shm)"
                            .into(),
                    )
                }
                other => return Err(format!("unknown argument `{other}`")),
            }
        }
        if !out.describe && !valid_run_id(&out.run_id) {
            return Err("--run-id ID is required (letters and digits, at most 40)".into());
        }
        Ok(out)
    }
}

/// The whole life of a slave process (see the module docs): read the
/// configuration from stdin, build the slave with `build`, open the ports,
/// announce `READY <description>`, serve. With `--describe`, print
/// `DESCRIPTION <json>` from `describe` instead and exit. Failures print
/// `FAILED <json>` (a [`BuildFailure`]: message and keyed parameter errors).
/// `role` is `vehicle` or `bridge`.
pub fn slave_main<C, S, E, D>(
    role: &str,
    build: impl FnOnce(&C) -> Result<S, E>,
    describe: impl FnOnce(&C) -> Result<D, E>,
) -> std::process::ExitCode
where
    C: serde::de::DeserializeOwned,
    S: CoSimSlave,
    S::Info: serde::Serialize,
    S::Input: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    S::Output: ZeroCopySend + std::fmt::Debug + InterfaceData + 'static,
    D: serde::Serialize,
    E: Into<BuildFailure>,
{
    use std::io::Write;
    use std::process::ExitCode;
    quiet_iceoryx_logs();
    let fail = |f: BuildFailure| {
        println!(
            "FAILED {}",
            serde_json::to_string(&f).expect("failure serialises")
        );
        let _ = std::io::stdout().flush();
        eprintln!("{role}-proc: {f}");
        ExitCode::FAILURE
    };
    let plain = |message: String| BuildFailure {
        message,
        errors: Vec::new(),
    };
    let args = match SlaveArgs::parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => return fail(plain(e)),
    };
    if args.describe {
        let mut line = String::new();
        if let Err(e) = std::io::stdin().read_line(&mut line) {
            return fail(plain(format!("reading configuration: {e}")));
        }
        let config: C = match serde_json::from_str(&line) {
            Ok(c) => c,
            Err(e) => return fail(plain(format!("configuration: {e}"))),
        };
        return match describe(&config) {
            Ok(d) => {
                println!(
                    "DESCRIPTION {}",
                    serde_json::to_string(&d).expect("description serialises")
                );
                let _ = std::io::stdout().flush();
                ExitCode::SUCCESS
            }
            Err(e) => fail(e.into()),
        };
    }
    let (line, parent_alive) = match read_config_and_watch_parent() {
        Ok(v) => v,
        Err(e) => return fail(plain(format!("reading configuration: {e}"))),
    };
    let config: C = match serde_json::from_str(&line) {
        Ok(c) => c,
        Err(e) => return fail(plain(format!("configuration: {e}"))),
    };
    let mut slave = match build(&config) {
        Ok(s) => s,
        Err(e) => return fail(e.into()),
    };
    let node = match node(&args.run_id, &format!("{role}-proc")) {
        Ok(n) => n,
        Err(e) => return fail(plain(e.to_string())),
    };
    let endpoint = match SlaveEndpoint::<S::Input, S::Output>::open(
        &node,
        &args.run_id,
        role,
        "reply",
        "request",
        WaitPolicy::default(),
    ) {
        Ok(e) => e,
        Err(e) => return fail(plain(e.to_string())),
    };
    let info = serde_json::to_string(slave.info()).expect("info serialises");
    println!("READY {info}");
    let _ = std::io::stdout().flush();
    let layout = args.protocol_version.map(|v| Layout {
        protocol_version: v,
        ..Layout::of::<S::Input, S::Output>()
    });
    match serve(&mut slave, &endpoint, &parent_alive, layout) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{role}-proc: {e}");
            ExitCode::from(2)
        }
    }
}
