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
//!    process exits on its own (parent-death detection without signals);
//! 5. after `Terminate`, waits for **another configuration line** on stdin
//!    and repeats 2–4 on the same ports (*re-instantiation*: a sweep keeps one
//!    process pair per worker and reuses it for every run instead of
//!    spawning new processes). A failed re-instantiation prints `FAILED …`
//!    and the process waits for the next line; end-of-file ends it.
//! 6. a configuration line may be a JSON array of configurations instead (a
//!    *batch*, at most [`MAX_BATCH`], protocol v11): one model per element,
//!    one `READY`/`FAILED` line per element in order, then every built model
//!    is served on the role's batch services (`batch-request`,
//!    `batch-reply`, opened before the answers): each message carries one
//!    [`Request`] per run of the batch, each addressed to its
//!    [`Request::instance`] (its element's index), and is answered by one
//!    message of their replies ([`serve_batch`]), until each model received
//!    `Terminate`. One message and one wake-up each way per round, whatever
//!    the batch's size; a reply message carries the number of the request
//!    message it answers ([`Batch::message`], protocol v12). A process
//!    started with `--relay-to ROLE` relays a message so flagged to `ROLE`'s
//!    batch services as a whole ([`Batch::relay_message`], protocol v14).
//!
//! Started with `--echo`, it serves a raw `u64` ping-pong on the services
//! `vbi/ID/echo/{ping,pong}` (or, with `--echo-from` / `--echo-to`, passes
//! the value on between two other services) until it receives
//! [`ECHO_STOP`] — the iceoryx2 round trips `vbi bench` compares the
//! coupling exchange with.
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
//! services `vbi/ID/R/request-event`, `vbi/ID/R/reply-event`. The receiver
//! first polls its subscriber for a bounded budget ([`WaitPolicy`]: by default
//! up to 200 µs, yielding the core between polls, shortened after the peer
//! was repeatedly slow and suspended for a while when a yield shows the core
//! is contended), then announces itself on the run's *doorbell* page and
//! blocks on a futex there (`doorbell` module, protocol v10); a sender wakes
//! it only if it announced itself, so the common hand-off — the receiver still
//! polling — costs no system call. Without the page (it cannot be mapped) the
//! sender notifies the event after every send and the receiver blocks on
//! the event's listener. So idle processes do not burn a core and a loaded
//! machine is not handed whole time slices by spinning waiters. Each run
//! uses its own iceoryx2 prefix and root directory ([`iceoryx_config`]), so
//! runs side by side never see each other.
//!
//! Payloads are fixed-size `#[repr(C)]` structs ([`Request`], [`Reply`]) written
//! directly into loaned shared-memory samples and read in place: no
//! serialisation on the per-step path. Since protocol v13 every array of the
//! interface data starts on a 64-byte cache line ([`ContactLoads`]).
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

mod doorbell;
use doorbell::{Doorbell, Slot};

/// Version of this wire protocol; bumped on any change of the payload layout or semantics.
pub const PROTOCOL_VERSION: u32 = 15;

/// [`Request::flags`] bit: the request carries inputs to set first.
pub const FLAG_INPUT: u32 = 1;
/// [`Request::flags`] bit: `save_state()` before the operation.
pub const FLAG_SAVE: u32 = 2;
/// [`Request::flags`] bit: `restore_state()` before the operation.
pub const FLAG_RESTORE: u32 = 4;

/// Capacity of the status message in a [`Reply`], bytes.
pub const MESSAGE_CAPACITY: usize = 480;

/// The most instances one slave process serves at once (a batch, see the
/// module docs): the capacity of a [`Batch`] message.
pub const MAX_BATCH: usize = 64;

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
    /// A placeholder item of a relayed batch message (protocol v14, see
    /// [`Batch::relay_message`]): answered `Ok`, touching no model.
    Skip = 9,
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
            9 => Op::Skip,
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
    /// The instance addressed: 0 for a process serving one model, the
    /// model's index in its batch line otherwise (protocol v11).
    pub instance: u32,
    /// Padding; zero.
    pub reserved: u32,
    /// Step only, non-zero: after a successful step, send the outputs as a
    /// `Step` request straight to the peer of the slave's relay port
    /// (`--relay-to ROLE`), with sequence number `relay_seq`, flags
    /// `relay_flags | FLAG_INPUT` and the same `current` and `step`, right
    /// after publishing its reply. That reply is published *without*
    /// notifying the orchestrator, which waits for the peer's reply (the
    /// later one, so the orchestrator is woken once per iteration). Nothing
    /// is relayed when the step fails; the failed reply is then notified on
    /// the slave's own reply event and on the peer's (see [`ReplyWake`]).
    pub relay: u32,
    /// Flags of the relayed request (see `relay`).
    pub relay_flags: u32,
    /// Sequence number of the relayed request (see `relay`).
    pub relay_seq: u64,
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
    /// The instance that answers (the request's `instance`).
    pub instance: u32,
    /// Padding; zero.
    pub reserved: u32,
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

/// One message carrying the requests (or replies) of several instances
/// (protocol v11, a batch's services `batch-request` / `batch-reply`): the
/// first `count` items are meaningful, the reply to item `k` is item `k`.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
pub struct Batch<T: ZeroCopySend> {
    /// Meaningful items.
    pub count: u32,
    /// The message's number (protocol v12), modulo 2³²: a request message's is the
    /// orchestrator's count of the messages it sent (from 1), a reply's is
    /// that of the request message it answers — so that a message the
    /// services dropped (more in flight than their buffer) is reported as
    /// lost rather than read as another.
    pub message: u32,
    /// Protocol v14. In a request message to a process started with
    /// `--relay-to ROLE`, non-zero: besides answering the message (its reply
    /// published *without* notifying the orchestrator), send `ROLE`'s batch
    /// services a request message numbered `relay_message`, item for item:
    /// for each item that asked to relay ([`Request::relay`]) and whose step
    /// succeeded, the `Step` request carrying its outputs (as a single
    /// model's relay does), every other item an [`Op::Skip`] placeholder — so
    /// the peer answers the orchestrator once, and one wake-up serves both
    /// reply messages. A reply message echoes it. Zero otherwise.
    pub relay_message: u32,
    /// Padding; zero.
    pub reserved: u32,
    /// The items.
    pub items: [T; MAX_BATCH],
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

/// How a receiver waits for a message.
///
/// It polls its subscriber for at most `spin_max`, then announces itself on
/// the run's doorbell and blocks on its futex (without the doorbell: on the
/// iceoryx2 event listener) in slices of `slice`, checking the peer's
/// liveness between slices (a sender wakes an announced receiver, so a
/// blocked receiver wakes at once). Between polls it either yields the core
/// ([`SpinKind::Yield`], the default) or spins in place ([`SpinKind::Pure`]).
///
/// The spin adapts. Two yields within 50 ms that each take longer than
/// `contention` (another program's task got the core: a loaded machine)
/// switch the receiver to blocking at once for 200 ms — doubled, up to 3 s,
/// while contention is found again at the next probe; yields during the
/// endpoint's first 64 waits (the processes starting up) do not count. Two
/// spins in a row that end without a message (a peer slower than
/// `spin_max`) switch it to blocking for the next 16, 32, …
/// 1024 waits. So on a loaded machine the waiters block (being sleepers, they
/// preempt the CPU-bound neighbours when woken), and on an idle one they spin.
///
/// Why yield on an idle machine: the orchestrator and its two slaves are three
/// processes; on two cores a pure spin keeps one of them off the CPU until the
/// scheduler's tick (shm/inproc 3–8× on `quickstart.toml`, measured), and a
/// blocked wait costs 20–40 µs on a virtual machine whose idle vCPU halts
/// (firecracker with guest halt-polling off: 4.6–8×); yielding rotates the
/// three on two cores in about a microsecond (1.7×). Why not yield blindly:
/// with a CPU-bound neighbour on each core a yielding waiter hands it a whole
/// time slice per message (14.5× before this policy) — the contention test
/// catches exactly that.
#[derive(Clone, Copy, Debug)]
pub struct WaitPolicy {
    /// Longest spin before blocking; zero: always block.
    pub spin_max: Duration,
    /// What the receiver does between polls.
    pub spin: SpinKind,
    /// A yield longer than this means another program ran: stop spinning.
    pub contention: Duration,
    /// Blocking slice between liveness checks.
    pub slice: Duration,
}

/// What a spinning receiver does between polls ([`WaitPolicy`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SpinKind {
    /// `sched_yield`: lets the other processes of the run use this core.
    #[default]
    Yield,
    /// A pause instruction: for machines with a core for every process.
    Pure,
}

impl WaitPolicy {
    /// Never spin: block on the event at once (a receiver that should leave
    /// its core to others).
    #[must_use]
    pub fn blocking() -> Self {
        Self {
            spin_max: Duration::ZERO,
            ..Self::default()
        }
    }
}

impl Default for WaitPolicy {
    fn default() -> Self {
        Self {
            spin_max: Duration::from_micros(200),
            spin: SpinKind::Yield,
            contention: Duration::from_micros(100),
            slice: Duration::from_millis(20),
        }
    }
}

/// The adaptive spin of one receiver ([`WaitPolicy`]).
#[derive(Clone, Copy, Debug, Default)]
struct SpinBudget {
    /// Consecutive waits whose spin ended without a message.
    misses: u32,
    /// Blocked waits left before the next probe (slow peer).
    skip: u32,
    /// Length of the current back-off, waits.
    backoff: u32,
    /// Another program held the core: block until then.
    loaded_until: Option<Instant>,
    /// Length of the current loaded window.
    loaded_for: Duration,
    /// The last two contended yields (older first).
    recent_contention: [Option<Instant>; 2],
    /// Waits that ended in the spin / after blocking / spins ended by
    /// contention (for `vbi bench`).
    spun: u64,
    blocked: u64,
    contended: u64,
}

impl SpinBudget {
    /// First loaded window; doubled while contention is found again right
    /// after a window, up to [`SpinBudget::LOADED_MAX`].
    const LOADED_MIN: Duration = Duration::from_millis(200);
    const LOADED_MAX: Duration = Duration::from_secs(3);
    /// Two contended yields within this time open a loaded window. A
    /// single slow yield is no evidence of load: three processes polling on
    /// two cores (the orchestrator and both slaves) see one now and then
    /// (measured: ~5 per second and process, up to 4 ms); a CPU-bound
    /// neighbour makes every yield slow.
    const CONTENTION_BURST: Duration = Duration::from_millis(50);
    /// Contention counts as load only after this many waits of the
    /// endpoint: while the processes start (ports, models, the first
    /// requests: under 10 waits each) a waiter's yield hands the core to its
    /// own peer's set-up, which made every short run open a loaded window
    /// at once (measured: `quickstart.toml` over shm blocked for all of its
    /// 0.1 s loop, 2× slower).
    const WARMUP_WAITS: u64 = 64;

    fn budget(&mut self, cap: Duration, now: Instant) -> Duration {
        if let Some(until) = self.loaded_until {
            if now < until {
                return Duration::ZERO;
            }
            self.loaded_until = None;
        }
        if self.skip > 0 {
            self.skip -= 1;
            Duration::ZERO
        } else {
            cap
        }
    }

    fn record(&mut self, spun: bool, spin_for: Duration, contended: bool) {
        if spun {
            self.spun += 1;
            self.misses = 0;
            self.backoff = 0;
            self.loaded_for = Duration::ZERO;
            return;
        }
        self.blocked += 1;
        if contended && self.spun + self.blocked > Self::WARMUP_WAITS {
            self.contended += 1;
            let now = Instant::now();
            let burst = self.recent_contention[1]
                .is_some_and(|t| now.duration_since(t) < Self::CONTENTION_BURST);
            self.recent_contention = [self.recent_contention[1], Some(now)];
            if burst {
                // Sticky: a successful spin between two contended ones would
                // otherwise hand a neighbour a time slice every few messages.
                self.loaded_for = (self.loaded_for * 2).clamp(Self::LOADED_MIN, Self::LOADED_MAX);
                self.loaded_until = Some(now + self.loaded_for);
                self.recent_contention = [None, None];
            }
        } else if !spin_for.is_zero() {
            self.misses += 1;
            if self.misses >= 2 {
                self.backoff = (self.backoff * 2).clamp(16, 1024);
                self.skip = self.backoff;
                self.misses = 0;
            }
        }
    }
}

/// How the waits of an endpoint ended, since it was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WaitCounts {
    /// Messages found while spinning.
    pub spun: u64,
    /// Messages that needed a blocking wait (a wake-up through the event).
    pub blocked: u64,
    /// Spins ended because another program held the core.
    pub contended: u64,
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
    spin: std::cell::Cell<SpinBudget>,
    /// The run's doorbell (`None`: notify every message).
    doorbell: Option<Doorbell>,
    /// The doorbell slots of the sent and the received service's events.
    send_slot: Slot,
    recv_slot: Slot,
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

/// A publish–subscribe service of this protocol. Every side opens it with
/// the same settings; two publishers, because a `request` service is written
/// by the orchestrator and by a peer slave's relay port ([`Relay`]).
fn pubsub<T: ZeroCopySend + std::fmt::Debug + 'static>(
    node: &Node<ipc::Service>,
    run_id: &str,
    role: &str,
    kind: &str,
    buffer: usize,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    ShmError,
> {
    node.service_builder(&service_name(run_id, role, kind)?)
        .publish_subscribe::<T>()
        .max_publishers(2)
        .max_subscribers(1)
        .history_size(0)
        .subscriber_max_buffer_size(buffer)
        .open_or_create()
        .map_err(iox(kind))
}

/// The event service that goes with the publish–subscribe service `kind`.
fn event(
    node: &Node<ipc::Service>,
    run_id: &str,
    role: &str,
    kind: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, ShmError> {
    node.service_builder(&service_name(run_id, role, &format!("{kind}-event"))?)
        .event()
        .open_or_create()
        .map_err(iox("event"))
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
        Self::open_buffered(node, run_id, role, send_kind, recv_kind, policy, 4)
    }

    /// As [`Endpoint::open`], with `buffer` samples per subscriber (every
    /// side of a service must ask for the same).
    pub fn open_buffered(
        node: &Node<ipc::Service>,
        run_id: &str,
        role: &str,
        send_kind: &str,
        recv_kind: &str,
        policy: WaitPolicy,
        buffer: usize,
    ) -> Result<Self, ShmError> {
        let tx = pubsub::<S>(node, run_id, role, send_kind, buffer)?;
        let rx = pubsub::<R>(node, run_id, role, recv_kind, buffer)?;
        let tx_ev = event(node, run_id, role, send_kind)?;
        let rx_ev = event(node, run_id, role, recv_kind)?;
        Ok(Self {
            publisher: tx.publisher_builder().create().map_err(iox("publisher"))?,
            subscriber: rx
                .subscriber_builder()
                .create()
                .map_err(iox("subscriber"))?,
            notifier: tx_ev.notifier_builder().create().map_err(iox("notifier"))?,
            listener: rx_ev.listener_builder().create().map_err(iox("listener"))?,
            policy,
            spin: std::cell::Cell::new(SpinBudget::default()),
            doorbell: Doorbell::open(run_id),
            send_slot: Slot::of(role, send_kind),
            recv_slot: Slot::of(role, recv_kind),
        })
    }

    /// Loans a sample, lets `fill` write it in place (only what it writes is
    /// meaningful; see [`crate::InterfaceData`]), sends it and notifies the peer.
    pub fn send_with(&self, fill: impl FnOnce(&mut S)) -> Result<(), ShmError> {
        self.send_with_notify(|s| {
            fill(s);
            true
        })
    }

    /// As [`Endpoint::send_with`]; the receiver is notified only when `fill`
    /// returns `true` (a quiet message is found by polling, or after a
    /// notification on another event) and only if it announced that it
    /// blocks (the run's doorbell, protocol v10).
    pub fn send_with_notify(&self, fill: impl FnOnce(&mut S) -> bool) -> Result<(), ShmError> {
        let mut sample = loan(&self.publisher)?;
        let notify = fill(sample.payload_mut());
        sample.send().map_err(iox("send"))?;
        if notify {
            wake_receiver(self.doorbell.as_ref(), self.send_slot, &self.notifier)?;
        }
        Ok(())
    }

    /// Loans a sample to be filled in place and sent with [`Endpoint::publish`]
    /// (only what is written is meaningful; see [`crate::InterfaceData`]).
    pub fn loan(&self) -> Result<iceoryx2::sample_mut::SampleMut<ipc::Service, S, ()>, ShmError> {
        loan(&self.publisher)
    }

    /// Sends a loaned sample; wakes the receiver (if it announced that it
    /// blocks) when `notify`.
    pub fn publish(
        &self,
        sample: iceoryx2::sample_mut::SampleMut<ipc::Service, S, ()>,
        notify: bool,
    ) -> Result<(), ShmError> {
        sample.send().map_err(iox("send"))?;
        if notify {
            self.ring()?;
        }
        Ok(())
    }

    /// Waits for the next message (as [`Endpoint::receive_with`]) and returns
    /// it to be read in place; the sender's chunk is free again when it drops.
    pub fn receive_sample(
        &self,
        timeout: Option<Duration>,
        alive: impl FnMut() -> Result<(), ShmError>,
    ) -> Result<iceoryx2::sample::Sample<ipc::Service, R, ()>, ShmError> {
        self.wait_for_sample(None, timeout, alive)
    }

    /// As [`Endpoint::receive_sample`], blocking on `wake`'s event instead of
    /// this endpoint's own (see [`Endpoint::receive_waking_on`]).
    pub fn receive_sample_waking_on(
        &self,
        wake: Option<&ReplyWake>,
        timeout: Option<Duration>,
        alive: impl FnMut() -> Result<(), ShmError>,
    ) -> Result<iceoryx2::sample::Sample<ipc::Service, R, ()>, ShmError> {
        self.wait_for_sample(wake, timeout, alive)
    }

    /// Wakes the receiver if it announced that it blocks (after messages
    /// sent quietly with [`Endpoint::send_with_notify`]): a batch's master
    /// sends one request per instance, then rings once.
    pub fn ring(&self) -> Result<(), ShmError> {
        wake_receiver(self.doorbell.as_ref(), self.send_slot, &self.notifier)
    }

    /// Sets the wait policy (e.g. [`WaitPolicy::blocking`] for a receiver
    /// whose core another process needs).
    pub fn set_policy(&mut self, policy: WaitPolicy) {
        self.policy = policy;
    }

    /// The wait policy.
    #[must_use]
    pub fn policy(&self) -> WaitPolicy {
        self.policy
    }

    /// How the waits of this endpoint ended so far.
    #[must_use]
    pub fn wait_counts(&self) -> WaitCounts {
        let s = self.spin.get();
        WaitCounts {
            spun: s.spun,
            blocked: s.blocked,
            contended: s.contended,
        }
    }

    /// Waits for the next message and hands it to `read` in place. `alive` is
    /// called between blocking slices and may abort the wait; `timeout` bounds
    /// the whole wait. See [`WaitPolicy`] for how it waits.
    pub fn receive_with<T>(
        &self,
        timeout: Option<Duration>,
        alive: impl FnMut() -> Result<(), ShmError>,
        read: impl FnOnce(&R) -> T,
    ) -> Result<T, ShmError> {
        self.receive_waking_on(None, timeout, alive, read)
    }

    /// As [`Endpoint::receive_with`], but blocks on `wake`'s event instead
    /// of this endpoint's own (`None`: its own): for a message published
    /// quietly before another that is notified.
    pub fn receive_waking_on<T>(
        &self,
        wake: Option<&ReplyWake>,
        timeout: Option<Duration>,
        alive: impl FnMut() -> Result<(), ShmError>,
        read: impl FnOnce(&R) -> T,
    ) -> Result<T, ShmError> {
        let sample = self.wait_for_sample(wake, timeout, alive)?;
        Ok(read(sample.payload()))
    }

    fn wait_for_sample(
        &self,
        wake: Option<&ReplyWake>,
        timeout: Option<Duration>,
        mut alive: impl FnMut() -> Result<(), ShmError>,
    ) -> Result<iceoryx2::sample::Sample<ipc::Service, R, ()>, ShmError> {
        let listener = wake.map_or(&self.listener, |w| &w.listener);
        let slot = wake.map_or(self.recv_slot, |w| w.slot);
        // Raised before the last poll ahead of the first blocking wait,
        // lowered when this returns (see the doorbell module).
        let mut announced = None;
        let mut ticket = 0;
        let start = Instant::now();
        let mut budget = self.spin.get();
        let spin_for = budget.budget(self.policy.spin_max, start);
        self.spin.set(budget);
        let mut spinning = !spin_for.is_zero();
        let mut contended = false;
        let mut polls: u32 = 0;
        let mut has_blocked = false;
        loop {
            if let Some(sample) = self.subscriber.receive().map_err(iox("receive"))? {
                budget.record(spinning, spin_for, contended);
                self.spin.set(budget);
                return Ok(sample);
            }
            if spinning {
                match self.policy.spin {
                    SpinKind::Yield => {
                        let t = Instant::now();
                        std::thread::yield_now();
                        if t.elapsed() > self.policy.contention {
                            contended = true;
                            spinning = false;
                        }
                    }
                    SpinKind::Pure => std::hint::spin_loop(),
                }
                // The clock is read every 16 polls (pure) or every poll (yield).
                polls = polls.wrapping_add(1);
                if spinning
                    && (self.policy.spin == SpinKind::Yield || polls % 16 == 0)
                    && start.elapsed() >= spin_for
                {
                    spinning = false;
                }
                if spinning {
                    continue;
                }
            }
            let waited = start.elapsed();
            if let Some(t) = timeout {
                if waited >= t {
                    budget.record(false, spin_for, contended);
                    self.spin.set(budget);
                    // A dead peer explains the silence better than a timeout.
                    alive()?;
                    return Err(ShmError::Timeout(t));
                }
            }
            if announced.is_none() {
                if let Some(d) = &self.doorbell {
                    let a = d.announce(slot);
                    // Read before the poll that precedes the wait.
                    ticket = a.ticket();
                    announced = Some(a);
                    continue;
                }
            }
            // Asking whether the peer lives costs a system call (`wait4`, on
            // every blocking wait of a sweep: 88 000 for 84 runs); a live peer
            // rings within the first slice, so it is asked only after a block
            // that brought no message: a dead peer is found one slice later.
            if has_blocked {
                alive()?;
            }
            has_blocked = true;
            if let Some(a) = &announced {
                a.wait(ticket, self.policy.slice);
                ticket = a.ticket();
            } else {
                listener
                    .timed_wait(|_| {}, self.policy.slice)
                    .map_err(iox("wait"))?;
            }
        }
    }
}

/// After a sample was published: wakes its receiver through the run's
/// doorbell if it announced that it blocks, or, without a doorbell, notifies
/// the iceoryx2 event.
fn wake_receiver(
    doorbell: Option<&Doorbell>,
    slot: Slot,
    notifier: &Notifier<ipc::Service>,
) -> Result<(), ShmError> {
    match doorbell {
        Some(d) => d.ring(slot),
        None => {
            notifier.notify().map_err(iox("notify"))?;
        }
    }
    Ok(())
}

/// A slave's relay port: publishes `Step` requests carrying its outputs on
/// the `request` service of a peer role in the same run (the vehicle's
/// contact loads straight to the bridge, so a serial coupling iteration
/// needs three hand-offs instead of four; see [`Request::relay`]). The peer
/// answers the orchestrator, which chose the relayed sequence number and
/// flags, as if the orchestrator had sent the request.
pub struct Relay<T: ZeroCopySend + std::fmt::Debug + 'static> {
    publisher: Publisher<ipc::Service, Request<T>, ()>,
    notifier: Notifier<ipc::Service>,
    /// The run's doorbell and the slots of the peer's request and reply events.
    doorbell: Option<Doorbell>,
    slot: Slot,
    reply_slot: Slot,
    /// On the peer's reply event: wakes an orchestrator waiting for the
    /// peer's reply when this slave's relayed step failed (nothing relayed).
    reply_wake: Notifier<ipc::Service>,
}

/// A publisher on a peer's service and a notifier on its event.
type PeerSender<P> = (Publisher<ipc::Service, P, ()>, Notifier<ipc::Service>);

/// A relaying slave's publisher and notifier on `peer_role`'s `kind` service
/// (a second sender beside the orchestrator; buffer 4, as every side opens it).
fn peer_sender<P: ZeroCopySend + std::fmt::Debug + 'static>(
    node: &Node<ipc::Service>,
    run_id: &str,
    peer_role: &str,
    kind: &str,
) -> Result<PeerSender<P>, ShmError> {
    let publisher = pubsub::<P>(node, run_id, peer_role, kind, 4)?
        .publisher_builder()
        .create()
        .map_err(iox("relay publisher"))?;
    let notifier = event(node, run_id, peer_role, kind)?
        .notifier_builder()
        .create()
        .map_err(iox("relay notifier"))?;
    Ok((publisher, notifier))
}

/// A relayed request filled and not yet sent ([`Relay::prepare`]).
pub struct RelayedRequest<'a, T: ZeroCopySend + std::fmt::Debug + 'static> {
    sample: iceoryx2::sample_mut::SampleMut<ipc::Service, Request<T>, ()>,
    relay: &'a Relay<T>,
}

impl<T: ZeroCopySend + std::fmt::Debug + 'static> std::fmt::Debug for RelayedRequest<'_, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RelayedRequest").finish_non_exhaustive()
    }
}

impl<T: ZeroCopySend + std::fmt::Debug + 'static> RelayedRequest<'_, T> {
    /// Sends it and notifies the peer if it announced that it blocks.
    pub fn send(self) -> Result<(), ShmError> {
        self.sample.send().map_err(iox("send"))?;
        let relay = self.relay;
        wake_receiver(relay.doorbell.as_ref(), relay.slot, &relay.notifier)
    }
}

/// A listener on a role's reply event, beside the endpoint's own: the
/// orchestrator waits on the bridge's reply event while it polls for the
/// vehicle's reply to a relayed step (published quietly, before the
/// relayed request), so one wake-up serves both replies.
pub struct ReplyWake {
    listener: Listener<ipc::Service>,
    /// The doorbell slot of that event.
    slot: Slot,
}

impl std::fmt::Debug for ReplyWake {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplyWake").finish_non_exhaustive()
    }
}

impl ReplyWake {
    /// Opens a listener on `role`'s reply event in run `run_id`.
    pub fn open(node: &Node<ipc::Service>, run_id: &str, role: &str) -> Result<Self, ShmError> {
        Self::open_kind(node, run_id, role, "reply")
    }

    /// Opens a listener on `role`'s batch-reply event in run `run_id` (for
    /// a batch's relayed messages, [`Batch::relay_message`]).
    pub fn open_batch(
        node: &Node<ipc::Service>,
        run_id: &str,
        role: &str,
    ) -> Result<Self, ShmError> {
        Self::open_kind(node, run_id, role, "batch-reply")
    }

    fn open_kind(
        node: &Node<ipc::Service>,
        run_id: &str,
        role: &str,
        kind: &str,
    ) -> Result<Self, ShmError> {
        let ev = event(node, run_id, role, kind)?;
        Ok(Self {
            listener: ev
                .listener_builder()
                .create()
                .map_err(iox("reply wake listener"))?,
            slot: Slot::of(role, kind),
        })
    }
}

/// A batch-serving slave's relay port onto a peer role's batch services
/// (`--relay-to ROLE`, protocol v14, see [`Batch::relay_message`]), opened
/// with the first message that asks to relay (by then the peer serves its
/// batch, so its services exist).
pub struct BatchRelay<T: ZeroCopySend + std::fmt::Debug + 'static> {
    run_id: String,
    peer_role: String,
    ports: Option<BatchRelayPorts<T>>,
}

struct BatchRelayPorts<T: ZeroCopySend + std::fmt::Debug + 'static> {
    publisher: Publisher<ipc::Service, Batch<Request<T>>, ()>,
    notifier: Notifier<ipc::Service>,
    doorbell: Option<Doorbell>,
    slot: Slot,
}

impl<T: ZeroCopySend + std::fmt::Debug + 'static> std::fmt::Debug for BatchRelay<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchRelay")
            .field("peer_role", &self.peer_role)
            .field("open", &self.ports.is_some())
            .finish_non_exhaustive()
    }
}

impl<T: ZeroCopySend + std::fmt::Debug + 'static> BatchRelay<T> {
    /// A port onto `peer_role`'s batch requests in run `run_id`, not yet open.
    #[must_use]
    pub fn new(run_id: &str, peer_role: &str) -> Self {
        Self {
            run_id: run_id.to_owned(),
            peer_role: peer_role.to_owned(),
            ports: None,
        }
    }

    fn ports(&mut self, node: &Node<ipc::Service>) -> Result<&BatchRelayPorts<T>, ShmError> {
        if self.ports.is_none() {
            let (run_id, peer) = (self.run_id.as_str(), self.peer_role.as_str());
            // Same service settings as the peer's (`open_batch_endpoint`).
            let (publisher, notifier) = peer_sender(node, run_id, peer, "batch-request")?;
            self.ports = Some(BatchRelayPorts {
                publisher,
                notifier,
                doorbell: Doorbell::open(run_id),
                slot: Slot::of(peer, "batch-request"),
            });
        }
        Ok(self.ports.as_ref().expect("opened above"))
    }
}

impl<T: ZeroCopySend + std::fmt::Debug + 'static> std::fmt::Debug for Relay<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Relay").finish_non_exhaustive()
    }
}

impl<T: ZeroCopySend + std::fmt::Debug + InterfaceData + 'static> Relay<T> {
    /// Opens (or creates) the relay port onto `peer_role`'s requests in run `run_id`.
    pub fn open(
        node: &Node<ipc::Service>,
        run_id: &str,
        peer_role: &str,
    ) -> Result<Self, ShmError> {
        let (publisher, notifier) = peer_sender(node, run_id, peer_role, "request")?;
        Ok(Self {
            publisher,
            notifier,
            reply_wake: event(node, run_id, peer_role, "reply")?
                .notifier_builder()
                .create()
                .map_err(iox("relay reply-wake notifier"))?,
            doorbell: Doorbell::open(run_id),
            slot: Slot::of(peer_role, "request"),
            reply_slot: Slot::of(peer_role, "reply"),
        })
    }

    /// Wakes an orchestrator waiting for the peer's reply (this slave's
    /// relayed step failed: the peer will not answer).
    fn wake_peer_waiter(&self) -> Result<(), ShmError> {
        if let Some(d) = &self.doorbell {
            d.wake(self.reply_slot);
        }
        self.reply_wake.notify().map_err(iox("notify"))?;
        Ok(())
    }

    /// Fills `input` as the peer's `Step` request `seq` with `flags`, to be
    /// sent after this slave's reply ([`RelayedRequest::send`]).
    fn prepare(
        &self,
        seq: u64,
        flags: u32,
        current: u64,
        step: u64,
        input: &T,
    ) -> Result<RelayedRequest<'_, T>, ShmError> {
        let mut sample = loan(&self.publisher)?;
        let r = sample.payload_mut();
        r.seq = seq;
        r.op = Op::Step as u32;
        r.flags = flags | FLAG_INPUT;
        r.current = current;
        r.step = step;
        // A relaying process serves one model (relays are off in batches).
        r.instance = 0;
        r.reserved = 0;
        r.relay = 0;
        r.relay_flags = 0;
        r.relay_seq = 0;
        r.layout = Layout::default();
        r.input.copy_valid_from(input);
        Ok(RelayedRequest {
            sample,
            relay: self,
        })
    }
}

/// Loans a sample of `publisher` to be written in place (every loan of this
/// protocol). Debug builds check that the payload sits at its type's
/// alignment: the interface data's arrays are laid out on 64-byte lines
/// (protocol v13), which only holds in shared memory if iceoryx2 places the
/// chunk so.
fn loan<T: ZeroCopySend + std::fmt::Debug + 'static>(
    publisher: &Publisher<ipc::Service, T, ()>,
) -> Result<iceoryx2::sample_mut::SampleMut<ipc::Service, T, ()>, ShmError> {
    let sample = publisher.loan_uninit().map_err(iox("loan"))?;
    // SAFETY: the chunk is mmap'd shared memory, whose bytes are always
    // initialised (zero pages from the kernel or an earlier payload), and
    // every payload of this protocol is plain old data of integers and
    // floats, for which every bit pattern is a valid value.
    let mut sample = unsafe { sample.assume_init() };
    debug_assert_eq!(
        std::ptr::from_mut(sample.payload_mut()) as usize % std::mem::align_of::<T>(),
        0,
        "a shared-memory payload off its alignment"
    );
    Ok(sample)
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

/// What answering one request asks of the serve loop.
struct Answered<'r, T: ZeroCopySend + std::fmt::Debug + 'static> {
    /// The instance received `Terminate`.
    terminate: bool,
    /// A successful relayed step: the peer's request, to be sent after this
    /// reply (which goes out quietly).
    relayed: Option<RelayedRequest<'r, T>>,
    /// A relayed step failed: wake the orchestrator waiting for the peer.
    relay_failed: bool,
}

/// How [`answer`] treats a request's [`Request::relay`].
enum Relaying<'r, T: ZeroCopySend + std::fmt::Debug + 'static> {
    /// A process serving one model: a step asked to relay is relayed through
    /// this port (`None`: the process has none, and the step fails).
    Single(Option<&'r Relay<T>>),
    /// A batch: the message relays, not the request ([`serve_batch`]).
    Batch,
}

/// Answers `req` into `rep` with the model it addresses.
fn answer<'r, S>(
    slaves: &mut [Option<S>],
    req: &Request<S::Input>,
    rep: &mut Reply<S::Output>,
    layout: Layout,
    steps: &mut u64,
    fail_step: Option<u64>,
    relaying: Relaying<'r, S::Output>,
) -> Answered<'r, S::Output>
where
    S: CoSimSlave,
    S::Input: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    S::Output: ZeroCopySend + std::fmt::Debug + InterfaceData + 'static,
{
    let mut out = Answered {
        terminate: false,
        relayed: None,
        relay_failed: false,
    };
    rep.seq = req.seq;
    rep.instance = req.instance;
    rep.reserved = 0;
    rep.layout = layout;
    let Some(op) = Op::from_u32(req.op) else {
        write_status(rep, Status::Fatal, &format!("unknown op {}", req.op));
        return out;
    };
    if op == Op::Skip {
        write_status(rep, Status::Ok, "");
        return out;
    }
    let (single, relay) = match relaying {
        Relaying::Single(port) => (req.relay != 0, port),
        Relaying::Batch => (false, None),
    };
    let Some(slave) = slaves
        .get_mut(req.instance as usize)
        .and_then(Option::as_mut)
    else {
        write_status(
            rep,
            Status::Fatal,
            &format!("no model instance {} in this process", req.instance),
        );
        return out;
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
            out.relay_failed = op == Op::Step && single;
            write_result(rep, Err(e));
            return out;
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
            *steps += 1;
            let r = if fail_step == Some(*steps) {
                Err(SlaveError::Discard(format!(
                    "step request {steps} failed on purpose (--fail-step, testing only)"
                )))
            } else {
                slave
                    .do_step(Ticks(req.current), Ticks(req.step))
                    .and_then(|outcome| {
                        slave.get_outputs(&mut rep.output)?;
                        Ok(outcome)
                    })
            };
            let r = match (r, single, relay) {
                (Ok(outcome), true, Some(relay)) => relay
                    .prepare(
                        req.relay_seq,
                        req.relay_flags,
                        req.current,
                        req.step,
                        &rep.output,
                    )
                    .map(|request| {
                        out.relayed = Some(request);
                        outcome
                    })
                    .map_err(|e| SlaveError::Fatal(format!("relay: {e}"))),
                (Ok(_), true, None) => Err(SlaveError::Fatal(
                    "relay requested, but this process has no relay port \
                     (started without --relay-to)"
                        .into(),
                )),
                (r, _, _) => r,
            };
            out.relay_failed = single && r.is_err();
            write_result(rep, r);
        }
        Op::SaveState => write_result(rep, slave.save_state().map(|()| StepOutcome::Ok)),
        Op::RestoreState => write_result(rep, slave.restore_state().map(|()| StepOutcome::Ok)),
        Op::Terminate => {
            write_result(rep, slave.terminate().map(|()| StepOutcome::Ok));
            out.terminate = true;
        }
        Op::Skip => {} // answered above
    }
    out
}

fn parent_check(parent_alive: &AtomicBool) -> Result<(), ShmError> {
    if parent_alive.load(Ordering::Relaxed) {
        Ok(())
    } else {
        Err(ShmError::PeerGone(
            "orchestrator closed the control pipe".into(),
        ))
    }
}

/// Serves the models of `slaves` over `endpoint` (a request goes to the
/// model at its [`Request::instance`]; `None`: not built) until each built
/// one received `Terminate`, or until the orchestrator is gone
/// (`parent_alive` cleared by the stdin watcher). A `Step` request with
/// [`Request::relay`] set also sends the outputs through `relay`. `fail_step`: see
/// [`SlaveArgs::fail_step`] (testing only).
pub fn serve<S>(
    slaves: &mut [Option<S>],
    endpoint: &SlaveEndpoint<S::Input, S::Output>,
    relay: Option<&Relay<S::Output>>,
    parent_alive: &Arc<AtomicBool>,
    layout_override: Option<Layout>,
    fail_step: Option<u64>,
) -> Result<(), ShmError>
where
    S: CoSimSlave,
    S::Input: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    S::Output: ZeroCopySend + std::fmt::Debug + InterfaceData + 'static,
{
    let layout = layout_override.unwrap_or_else(Layout::of::<S::Input, S::Output>);
    let alive = || parent_check(parent_alive);
    let mut steps: u64 = 0;
    let mut live = slaves.iter().filter(|s| s.is_some()).count();
    while live > 0 {
        // The reply is built while the request sample is still borrowed, so
        // inputs are read in place and outputs written in place.
        let result = endpoint.receive_with(None, alive, |req: &Request<S::Input>| {
            let mut answered = None;
            let sent = endpoint.send_with_notify(|rep: &mut Reply<S::Output>| {
                let a = answer(
                    slaves,
                    req,
                    rep,
                    layout,
                    &mut steps,
                    fail_step,
                    Relaying::Single(relay),
                );
                // Quiet for a relayed step: the orchestrator is woken by the
                // peer's reply.
                let notify = a.relayed.is_none();
                answered = Some(a);
                notify
            });
            let a = answered.expect("the reply was written");
            // The relayed request goes out after this reply: when the peer's
            // reply reaches the orchestrator, this one is already there.
            sent.and_then(|()| match (a.relayed, relay) {
                (Some(request), _) => request.send(),
                (None, Some(relay)) if a.relay_failed => relay.wake_peer_waiter(),
                _ => Ok(()),
            })
            .map(|()| (req.instance, a.terminate))
        });
        let (instance, terminate) = result??;
        if terminate {
            retire(slaves, instance as usize, &mut live);
        }
    }
    Ok(())
}

/// Frees the model at `instance` after its `Terminate` (the others go on),
/// counting it off `live`.
fn retire<S>(slaves: &mut [Option<S>], instance: usize, live: &mut usize) {
    if let Some(slot) = slaves.get_mut(instance) {
        if slot.take().is_some() {
            *live -= 1;
        }
    }
}

/// The slave side of a batch's services (protocol v11).
pub type SlaveBatchEndpoint<I, O> = Endpoint<Batch<Reply<O>>, Batch<Request<I>>>;
/// The orchestrator side of a batch's services.
pub type MasterBatchEndpoint<I, O> = Endpoint<Batch<Request<I>>, Batch<Reply<O>>>;

/// Opens a role's batch services (`batch-request`, `batch-reply`): few
/// samples of many items each.
pub fn open_batch_endpoint<S, R>(
    node: &Node<ipc::Service>,
    run_id: &str,
    role: &str,
    master: bool,
    policy: WaitPolicy,
) -> Result<Endpoint<S, R>, ShmError>
where
    S: ZeroCopySend + std::fmt::Debug + 'static,
    R: ZeroCopySend + std::fmt::Debug + 'static,
{
    let (send, recv) = if master {
        ("batch-request", "batch-reply")
    } else {
        ("batch-reply", "batch-request")
    };
    Endpoint::open_buffered(node, run_id, role, send, recv, policy, 4)
}

/// Serves a batch of models (a batch line's) over the batch services: each
/// message carries one request per run of the batch and is answered by one
/// message with their replies, item for item, sent once all are answered
/// (one wake-up of the orchestrator per message). Until each built model
/// received `Terminate`, or the orchestrator is gone.
///
/// `relay` (a process started with `--relay-to ROLE`): a message with
/// [`Batch::relay_message`] set is also relayed to `ROLE` through it. The
/// process takes messages in their numbers' order: the orchestrator's and
/// a relaying peer's (two publishers) may arrive the other way round.
pub fn serve_batch<S>(
    slaves: &mut [Option<S>],
    endpoint: &SlaveBatchEndpoint<S::Input, S::Output>,
    mut relay: Option<(&Node<ipc::Service>, &mut BatchRelay<S::Output>)>,
    parent_alive: &Arc<AtomicBool>,
    layout_override: Option<Layout>,
    fail_step: Option<u64>,
) -> Result<(), ShmError>
where
    S: CoSimSlave,
    S::Input: ZeroCopySend + std::fmt::Debug + Copy + 'static,
    S::Output: ZeroCopySend + std::fmt::Debug + InterfaceData + 'static,
{
    let layout = layout_override.unwrap_or_else(Layout::of::<S::Input, S::Output>);
    let alive = || parent_check(parent_alive);
    let mut steps: u64 = 0;
    let mut live = slaves.iter().filter(|s| s.is_some()).count();
    // The number of the next message to serve (unknown before the first:
    // a batch starts with the orchestrator's messages), and a message that
    // came before it. At most one can: the orchestrator sends a message past
    // one relayed to this process only after reading the relaying peer's
    // reply to an earlier message, and the next only after this process has
    // answered it.
    let mut next: Option<u32> = None;
    let mut held = None;
    while live > 0 {
        let sample = match held.take() {
            Some(s) if Some(message_of(&s)) == next => s,
            early => {
                let s = endpoint.receive_sample(None, alive)?;
                let m = message_of(&s);
                match next {
                    Some(n) if m != n => {
                        if early.is_some() || m.wrapping_sub(n) >= 1 << 31 {
                            return Err(ShmError::Protocol(format!(
                                "batch message {m} while waiting for message {n}"
                            )));
                        }
                        held = Some(s);
                        continue;
                    }
                    _ => {
                        held = early;
                        s
                    }
                }
            }
        };
        let batch = sample.payload();
        next = Some(batch.message.wrapping_add(1));
        let n = (batch.count as usize).min(MAX_BATCH);
        let mut reply = endpoint.loan()?;
        let out = reply.payload_mut();
        out.count = n as u32;
        out.message = batch.message;
        out.relay_message = batch.relay_message;
        out.reserved = 0;
        let mut terminated: u64 = 0;
        for (req, rep) in batch.items[..n].iter().zip(&mut out.items[..n]) {
            let a = answer(
                slaves,
                req,
                rep,
                layout,
                &mut steps,
                fail_step,
                Relaying::Batch,
            );
            if a.terminate {
                terminated |= 1 << req.instance;
            }
        }
        if batch.relay_message == 0 {
            endpoint.publish(reply, true)?;
        } else {
            let Some((node, port)) = relay.as_mut() else {
                return Err(ShmError::Protocol(
                    "a batch message to relay, but this process has no relay port \
                     (started without --relay-to)"
                        .into(),
                ));
            };
            let ports = port.ports(node)?;
            let mut relayed = loan(&ports.publisher)?;
            fill_relayed(batch, reply.payload(), relayed.payload_mut());
            // The reply first, quietly: when the peer's reply wakes the
            // orchestrator, this one is there.
            endpoint.publish(reply, false)?;
            relayed.send().map_err(iox("send"))?;
            wake_receiver(ports.doorbell.as_ref(), ports.slot, &ports.notifier)?;
        }
        drop(sample);
        for i in 0..MAX_BATCH {
            if terminated & (1 << i) != 0 {
                retire(slaves, i, &mut live);
            }
        }
    }
    Ok(())
}

fn message_of<T: ZeroCopySend + std::fmt::Debug>(
    s: &iceoryx2::sample::Sample<ipc::Service, Batch<T>, ()>,
) -> u32 {
    s.payload().message
}

/// The peer's request message relaying `batch` (see [`Batch::relay_message`]),
/// answered by `replies`. Item `k` addresses instance `k`'s model in the
/// peer as in this process: the orchestrator numbers a batch's models alike
/// in both.
fn fill_relayed<I, O>(
    batch: &Batch<Request<I>>,
    replies: &Batch<Reply<O>>,
    relayed: &mut Batch<Request<O>>,
) where
    I: ZeroCopySend,
    O: ZeroCopySend + InterfaceData,
{
    let n = (batch.count as usize).min(MAX_BATCH);
    relayed.count = n as u32;
    relayed.message = batch.relay_message;
    relayed.relay_message = 0;
    relayed.reserved = 0;
    for ((req, rep), r) in batch.items[..n]
        .iter()
        .zip(&replies.items[..n])
        .zip(&mut relayed.items[..n])
    {
        let ok = rep.status == Status::Ok as u32 || rep.status == Status::Warning as u32;
        let relays = req.relay != 0 && req.op == Op::Step as u32 && ok;
        r.instance = req.instance;
        r.reserved = 0;
        r.current = req.current;
        r.step = req.step;
        r.relay = 0;
        r.relay_flags = 0;
        r.relay_seq = 0;
        r.layout = Layout::default();
        if relays {
            r.seq = req.relay_seq;
            r.op = Op::Step as u32;
            r.flags = req.relay_flags | FLAG_INPUT;
            r.input.copy_valid_from(&rep.output);
        } else {
            r.seq = 0;
            r.op = Op::Skip as u32;
            r.flags = 0;
        }
    }
}

/// The slave's control pipe (its stdin): configuration lines from the
/// orchestrator, and end-of-file when the orchestrator is gone or done.
#[derive(Debug)]
pub struct ControlPipe {
    /// Cleared at end-of-file (the orchestrator died or closed the pipe).
    pub alive: Arc<AtomicBool>,
    lines: std::sync::mpsc::Receiver<String>,
}

impl ControlPipe {
    /// Starts the watcher thread on stdin.
    #[must_use]
    pub fn watch_stdin() -> Self {
        use std::io::BufRead;
        let alive = Arc::new(AtomicBool::new(true));
        let flag = alive.clone();
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let stdin = std::io::stdin();
            let mut lock = stdin.lock();
            loop {
                let mut line = String::new();
                match lock.read_line(&mut line) {
                    Ok(0) | Err(_) => break,
                    Ok(_) if line.trim().is_empty() => {}
                    Ok(_) => {
                        if tx.send(line).is_err() {
                            break;
                        }
                    }
                }
            }
            flag.store(false, Ordering::Relaxed);
            drop(tx);
            // A slave blocked in computation still notices via its wait
            // slices, and an idle one waiting for a configuration sees the
            // closed channel; one that never waits again (stuck) is ended here
            // after a grace period.
            std::thread::sleep(Duration::from_secs(2));
            std::process::exit(3);
        });
        Self { alive, lines }
    }

    /// The next configuration line; `None` at end-of-file.
    #[must_use]
    pub fn next_config(&self) -> Option<String> {
        self.lines.recv().ok()
    }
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
    /// `--fail-step N` (testing only: the process's `N`th `Step` request
    /// fails with `Discard`, as an FMU answering `fmi3Discard` would).
    pub fail_step: Option<u64>,
    /// `--spin-us N`: the spin while waiting for requests
    /// ([`WaitPolicy::spin_max`]); absent or 0: block at once.
    pub spin_us: u64,
    /// `--pure-spin`: spin in place instead of yielding ([`SpinKind::Pure`]).
    pub pure_spin: bool,
    /// `--echo`: no model; answer `u64` pings on `vbi/ID/echo/ping` with
    /// pongs (the raw iceoryx2 round trip for `vbi bench`, see [`echo`]).
    pub echo: bool,
    /// `--echo-from KIND` / `--echo-to KIND`: with `--echo`, answer on
    /// `vbi/ID/echo/KIND` instead of `ping` / `pong` (two echo processes
    /// chained by a middle service make the three-process ring of
    /// [`ECHO_RING_MIDDLE`]).
    pub echo_from: Option<String>,
    /// See `echo_from`.
    pub echo_to: Option<String>,
    /// `--relay-to ROLE`: open a [`Relay`] port onto `ROLE`'s requests in
    /// the same run (the orchestrator starts the vehicle with `--relay-to bridge`).
    pub relay_to: Option<String>,
}

impl SlaveArgs {
    /// Parses `--run-id ID [--protocol-version N]` or `--describe`.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self, String> {
        let mut out = SlaveArgs::default();
        let mut it = args.into_iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--run-id" => out.run_id = it.next().ok_or("--run-id needs a value")?,
                "--relay-to" => {
                    let role = it.next().ok_or("--relay-to needs a role")?;
                    if !valid_run_id(&role) {
                        return Err(format!("bad --relay-to `{role}`"));
                    }
                    out.relay_to = Some(role);
                }
                "--describe" => out.describe = true,
                "--pure-spin" => out.pure_spin = true,
                "--echo" => out.echo = true,
                "--echo-from" | "--echo-to" => {
                    let kind = it.next().ok_or(format!("{a} needs a service kind"))?;
                    if !valid_run_id(&kind) {
                        return Err(format!("bad {a} `{kind}`"));
                    }
                    if a == "--echo-from" {
                        out.echo_from = Some(kind);
                    } else {
                        out.echo_to = Some(kind);
                    }
                }
                "--spin-us" => {
                    let v = it.next().ok_or("--spin-us needs a value")?;
                    out.spin_us = v.parse().map_err(|_| format!("bad --spin-us `{v}`"))?;
                }
                "--protocol-version" => {
                    let v = it.next().ok_or("--protocol-version needs a value")?;
                    out.protocol_version = Some(
                        v.parse()
                            .map_err(|_| format!("bad --protocol-version `{v}`"))?,
                    );
                }
                "--fail-step" => {
                    let v = it.next().ok_or("--fail-step needs a value")?;
                    out.fail_step = Some(v.parse().map_err(|_| format!("bad --fail-step `{v}`"))?);
                }
                "--help" | "-h" => {
                    return Err(
                        "usage: <slave> --run-id ID [--spin-us N] [--pure-spin] [--relay-to ROLE] | --describe   (started by \
                         `vbi`; reads its JSON configuration lines from stdin, see interfaces::shm)"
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

/// The value that ends an [`echo`] process (passed on before it ends).
pub const ECHO_STOP: u64 = u64::MAX;

/// The service between the two echo processes of `vbi bench`'s ring
/// (`ping` → first → [`ECHO_RING_MIDDLE`] → second → `pong`): the path of a
/// relayed coupling iteration (orchestrator → vehicle → bridge →
/// orchestrator) with nothing computed on it.
pub const ECHO_RING_MIDDLE: &str = "ring";

/// `--echo` mode: answers each `u64` ping with the same value as a pong
/// (or passes what `--echo-from` brings on to `--echo-to`), until
/// [`ECHO_STOP`] or end-of-file on stdin. Prints `READY` once its ports
/// exist. The same wait policy as a slave (`--spin-us`, `--pure-spin`), so
/// the round trip it gives is the floor of a slave exchange.
pub fn echo(args: &SlaveArgs) -> Result<(), ShmError> {
    use std::io::Write;
    let node = node(&args.run_id, "echo")?;
    let endpoint = Endpoint::<u64, u64>::open(
        &node,
        &args.run_id,
        "echo",
        args.echo_to.as_deref().unwrap_or("pong"),
        args.echo_from.as_deref().unwrap_or("ping"),
        WaitPolicy {
            spin_max: Duration::from_micros(args.spin_us),
            spin: if args.pure_spin {
                SpinKind::Pure
            } else {
                SpinKind::Yield
            },
            ..WaitPolicy::default()
        },
    )?;
    let pipe = ControlPipe::watch_stdin();
    println!("READY {{}}");
    let _ = std::io::stdout().flush();
    let alive = || {
        if pipe.alive.load(Ordering::Relaxed) {
            Ok(())
        } else {
            Err(ShmError::PeerGone("control pipe closed".into()))
        }
    };
    loop {
        let v = match endpoint.receive_with(None, alive, |v: &u64| *v) {
            Ok(v) => v,
            // The bench closed our stdin: a normal end.
            Err(ShmError::PeerGone(_)) => return Ok(()),
            Err(e) => return Err(e),
        };
        endpoint.send_with(|p: &mut u64| *p = v)?;
        if v == ECHO_STOP {
            return Ok(());
        }
    }
}

/// The whole life of a slave process (see the module docs): read the
/// configuration from stdin, build the slave with `build`, open the ports,
/// announce `READY <description>`, serve. After `Terminate` the process waits
/// for another configuration line and serves the new model on the same ports
/// (re-instantiation: a sweep's pool reuses its processes), until stdin
/// closes. With `--describe`, print `DESCRIPTION <json>` from `describe`
/// instead and exit. Failures print `FAILED <json>` (a [`BuildFailure`]:
/// message and keyed parameter errors); a failed first instantiation ends the
/// process, a failed re-instantiation leaves it waiting for the next one.
/// `role` is `vehicle` or `bridge`.
pub fn slave_main<C, S, E, D>(
    role: &str,
    mut build: impl FnMut(&C) -> Result<S, E>,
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
    let announce_failure = |f: &BuildFailure| {
        println!(
            "FAILED {}",
            serde_json::to_string(f).expect("failure serialises")
        );
        let _ = std::io::stdout().flush();
        eprintln!("{role}-proc: {f}");
    };
    let fail = |f: BuildFailure| {
        announce_failure(&f);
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
    if args.echo {
        return match echo(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("{role}-proc: {e}");
                ExitCode::from(2)
            }
        };
    }
    // A line is one configuration (a JSON object) or a batch of them (a
    // JSON array: one model per element, instance = its index).
    let mut instantiate = |line: &str| -> (bool, Vec<Result<S, BuildFailure>>) {
        if line.trim_start().starts_with('[') {
            let configs: Vec<serde_json::Value> = match serde_json::from_str(line) {
                Ok(c) => c,
                Err(e) => return (true, vec![Err(plain(format!("batch configuration: {e}")))]),
            };
            if configs.len() > MAX_BATCH {
                let f = plain(format!(
                    "a batch of {} models; at most {MAX_BATCH} per process",
                    configs.len()
                ));
                return (true, configs.iter().map(|_| Err(f.clone())).collect());
            }
            let built = configs
                .into_iter()
                .map(|v| {
                    let config: C = serde_json::from_value(v)
                        .map_err(|e| plain(format!("configuration: {e}")))?;
                    build(&config).map_err(Into::into)
                })
                .collect();
            return (true, built);
        }
        let one = serde_json::from_str::<C>(line)
            .map_err(|e| plain(format!("configuration: {e}")))
            .and_then(|config| build(&config).map_err(Into::into));
        (false, vec![one])
    };
    let pipe = ControlPipe::watch_stdin();
    let Some(line) = pipe.next_config() else {
        return fail(plain(
            "reading configuration: no configuration line on stdin".into(),
        ));
    };
    let (batch, mut built) = instantiate(&line);
    if !batch {
        // A single model that cannot be built ends a new process.
        if let [Err(f)] = built.as_slice() {
            return fail(f.clone());
        }
    }
    let node = match node(&args.run_id, &format!("{role}-proc")) {
        Ok(n) => n,
        Err(e) => return fail(plain(e.to_string())),
    };
    let policy = WaitPolicy {
        spin_max: Duration::from_micros(args.spin_us),
        spin: if args.pure_spin {
            SpinKind::Pure
        } else {
            SpinKind::Yield
        },
        ..WaitPolicy::default()
    };
    let endpoint = match SlaveEndpoint::<S::Input, S::Output>::open(
        &node,
        &args.run_id,
        role,
        "reply",
        "request",
        policy,
    ) {
        Ok(e) => e,
        Err(e) => return fail(plain(e.to_string())),
    };
    let relay = match args
        .relay_to
        .as_deref()
        .map(|peer| Relay::<S::Output>::open(&node, &args.run_id, peer))
        .transpose()
    {
        Ok(r) => r,
        Err(e) => return fail(plain(e.to_string())),
    };
    let layout = args.protocol_version.map(|v| Layout {
        protocol_version: v,
        ..Layout::of::<S::Input, S::Output>()
    });
    let mut batch_relay = args
        .relay_to
        .as_deref()
        .map(|peer| BatchRelay::<S::Output>::new(&args.run_id, peer));
    // The batch services, opened with the first batch line (before its
    // answers: the orchestrator opens them once it has them).
    let mut batch_endpoint: Option<SlaveBatchEndpoint<S::Input, S::Output>> = None;
    let mut batch = batch;
    loop {
        if batch && batch_endpoint.is_none() {
            match open_batch_endpoint(&node, &args.run_id, role, false, WaitPolicy::blocking()) {
                Ok(e) => batch_endpoint = Some(e),
                Err(e) => return fail(plain(e.to_string())),
            }
        }
        // One line per model, in order: `READY <description>` or `FAILED …`.
        let mut slaves: Vec<Option<S>> = built
            .into_iter()
            .map(|r| match r {
                Ok(slave) => {
                    let info = serde_json::to_string(slave.info()).expect("info serialises");
                    println!("READY {info}");
                    Some(slave)
                }
                Err(f) => {
                    announce_failure(&f);
                    None
                }
            })
            .collect();
        let _ = std::io::stdout().flush();
        // A batch's requests come in messages of one request per run, after
        // the orchestrator has run every run's turn: the process waits by
        // blocking (the batch endpoint's policy), leaving the core to the
        // processes that compute meanwhile.
        let served = match (&batch_endpoint, batch) {
            (Some(be), true) => serve_batch(
                &mut slaves,
                be,
                batch_relay.as_mut().map(|r| (&node, r)),
                &pipe.alive,
                layout,
                args.fail_step,
            ),
            _ => serve(
                &mut slaves,
                &endpoint,
                relay.as_ref(),
                &pipe.alive,
                layout,
                args.fail_step,
            ),
        };
        if let Err(e) = served {
            eprintln!("{role}-proc: {e}");
            return ExitCode::from(2);
        }
        // Every model terminated (and freed): wait for the next line.
        drop(slaves);
        let Some(line) = pipe.next_config() else {
            return ExitCode::SUCCESS;
        };
        (batch, built) = instantiate(&line);
    }
}

#[cfg(test)]
mod wait_policy_tests {
    use super::*;

    /// A budget past the start-up waits, as in a running time loop.
    fn warm() -> SpinBudget {
        let mut b = SpinBudget::default();
        for _ in 0..=SpinBudget::WARMUP_WAITS {
            b.record(true, Duration::from_micros(200), false);
        }
        b
    }

    #[test]
    fn slow_yields_while_the_processes_start_open_no_loaded_window() {
        let cap = Duration::from_micros(200);
        let mut b = SpinBudget::default();
        // The first waits of a run: each ends in a contended yield (the
        // core went to the peer's set-up), in quick succession.
        for _ in 0..8 {
            b.record(false, cap, true);
            b.record(true, cap, false);
        }
        assert_eq!(b.loaded_until, None);
        assert_eq!(b.budget(cap, Instant::now()), cap);
        // The same pattern once warm opens the window.
        let mut w = warm();
        w.record(false, cap, true);
        w.record(true, cap, false);
        w.record(false, cap, true);
        assert_eq!(w.budget(cap, Instant::now()), Duration::ZERO);
    }

    #[test]
    fn one_slow_yield_is_no_load_two_in_a_burst_are() {
        let cap = Duration::from_micros(200);
        let mut b = warm();
        let now = Instant::now();
        // A single contended yield ends that spin only.
        b.record(false, cap, true);
        assert_eq!(b.budget(cap, now), cap);
        b.record(true, cap, false);
        // Another within the burst time: two in 50 ms open the window.
        b.record(false, cap, true);
        assert_eq!(b.budget(cap, Instant::now()), Duration::ZERO);
        assert!(b.loaded_for >= SpinBudget::LOADED_MIN);
        // After the window, a successful spin closes it for good.
        let later = Instant::now() + SpinBudget::LOADED_MAX + Duration::from_secs(1);
        assert_eq!(b.budget(cap, later), cap);
        b.record(true, cap, false);
        assert_eq!(b.loaded_for, Duration::ZERO);
    }

    #[test]
    fn a_slow_peer_is_waited_for_by_blocking_then_probed_again() {
        let cap = Duration::from_micros(200);
        let mut b = SpinBudget::default();
        let now = Instant::now();
        b.record(false, cap, false);
        assert_eq!(b.budget(cap, now), cap);
        b.record(false, cap, false);
        // Two misses: the next 16 waits block without spinning, then probe.
        for _ in 0..16 {
            assert_eq!(b.budget(cap, now), Duration::ZERO);
        }
        assert_eq!(b.budget(cap, now), cap);
    }
}

#[cfg(test)]
mod batch_order_tests {
    use super::*;
    use crate::slave::SlaveState;
    use crate::BridgeDescription;

    /// Logs the `current` tick of every step it takes.
    struct Logging {
        steps: Arc<std::sync::Mutex<Vec<u64>>>,
    }

    impl CoSimSlave for Logging {
        type Input = ContactLoads;
        type Output = DeckResponse;
        type Info = BridgeDescription;
        fn info(&self) -> &BridgeDescription {
            unreachable!("not asked by serve_batch")
        }
        fn state(&self) -> SlaveState {
            SlaveState::StepMode
        }
        fn enter_initialization_mode(&mut self, _: Ticks) -> Result<StepOutcome, SlaveError> {
            Ok(StepOutcome::Ok)
        }
        fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
            Ok(StepOutcome::Ok)
        }
        fn set_inputs(&mut self, _: &ContactLoads) -> Result<(), SlaveError> {
            Ok(())
        }
        fn get_outputs(&mut self, _: &mut DeckResponse) -> Result<(), SlaveError> {
            Ok(())
        }
        fn do_step(&mut self, current: Ticks, _: Ticks) -> Result<StepOutcome, SlaveError> {
            self.steps.lock().unwrap().push(current.0);
            Ok(StepOutcome::Ok)
        }
        fn save_state(&mut self) -> Result<(), SlaveError> {
            Ok(())
        }
        fn restore_state(&mut self) -> Result<(), SlaveError> {
            Ok(())
        }
        fn terminate(&mut self) -> Result<(), SlaveError> {
            Ok(())
        }
    }

    fn fill(b: &mut Batch<Request<ContactLoads>>, message: u32, op: Op, current: u64) {
        b.count = 1;
        b.message = message;
        b.relay_message = 0;
        b.reserved = 0;
        let r = &mut b.items[0];
        r.seq = u64::from(message);
        r.op = op as u32;
        r.flags = 0;
        r.current = current;
        r.step = 1;
        r.instance = 0;
        r.reserved = 0;
        r.relay = 0;
        r.relay_flags = 0;
        r.relay_seq = 0;
        r.layout = Layout::of::<ContactLoads, DeckResponse>();
    }

    /// A batch-serving process takes its messages in their numbers' order:
    /// a message the orchestrator sent past one a peer relays to it
    /// (protocol v14) waits until the relayed one has arrived and been
    /// answered, whichever came first.
    #[test]
    fn a_message_that_overtook_a_relayed_one_is_served_after_it() {
        let run_id = format!("ordertest{}", std::process::id());
        let steps = Arc::new(std::sync::Mutex::new(Vec::new()));
        let node = node(&run_id, "orchestrator").unwrap();
        let master: MasterBatchEndpoint<ContactLoads, DeckResponse> =
            open_batch_endpoint(&node, &run_id, "bridge", true, WaitPolicy::blocking()).unwrap();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let served = {
            let (run_id, steps) = (run_id.clone(), steps.clone());
            std::thread::spawn(move || {
                let node = super::node(&run_id, "bridge").unwrap();
                let endpoint: SlaveBatchEndpoint<ContactLoads, DeckResponse> =
                    open_batch_endpoint(&node, &run_id, "bridge", false, WaitPolicy::blocking())
                        .unwrap();
                ready_tx.send(()).unwrap();
                let mut slaves = vec![Some(Logging { steps })];
                let alive = Arc::new(AtomicBool::new(true));
                serve_batch(&mut slaves, &endpoint, None, &alive, None, None)
            })
        };
        ready_rx.recv().unwrap();
        let mut relay = BatchRelay::<ContactLoads>::new(&run_id, "bridge");
        let ports = relay.ports(&node).unwrap();
        let reply = |expected: u32| {
            let s = master
                .receive_sample(Some(Duration::from_secs(10)), || Ok(()))
                .unwrap();
            assert_eq!(s.payload().message, expected);
            assert_eq!(s.payload().items[0].seq, u64::from(expected));
        };
        let send = |message: u32, op: Op, current: u64| {
            let mut m = master.loan().unwrap();
            fill(m.payload_mut(), message, op, current);
            master.publish(m, true).unwrap();
        };
        send(1, Op::Step, 10);
        reply(1);
        // Message 3 from the orchestrator before message 2 from the peer.
        send(3, Op::Step, 30);
        std::thread::sleep(Duration::from_millis(50));
        let mut m = loan(&ports.publisher).unwrap();
        fill(m.payload_mut(), 2, Op::Step, 20);
        m.send().unwrap();
        wake_receiver(ports.doorbell.as_ref(), ports.slot, &ports.notifier).unwrap();
        reply(2);
        reply(3);
        send(4, Op::Terminate, 0);
        reply(4);
        served.join().unwrap().unwrap();
        assert_eq!(*steps.lock().unwrap(), vec![10, 20, 30]);
        drop((relay, master, node));
        let _ = std::fs::remove_dir_all(root_dir(&run_id));
        for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
            if e.file_name()
                .to_string_lossy()
                .starts_with(&shm_prefix(&run_id))
            {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

#[cfg(test)]
mod slave_args_tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<SlaveArgs, String> {
        SlaveArgs::parse(args.iter().map(|a| (*a).to_string()))
    }

    /// An echo process of the bench's ring is told which services it joins;
    /// a kind that is not a plain name (it becomes part of a service name
    /// and a doorbell slot) is refused, as is a missing one.
    #[test]
    fn echo_services_are_named_plainly_or_refused() {
        let a = parse(&["--run-id", "r1", "--echo", "--echo-to", ECHO_RING_MIDDLE]).unwrap();
        assert!(a.echo);
        assert_eq!(a.echo_from, None);
        assert_eq!(a.echo_to.as_deref(), Some(ECHO_RING_MIDDLE));
        let b = parse(&["--run-id", "r1", "--echo", "--echo-from", "ring"]).unwrap();
        assert_eq!(b.echo_from.as_deref(), Some("ring"));
        assert!(parse(&["--run-id", "r1", "--echo", "--echo-from", "a/b"])
            .unwrap_err()
            .contains("--echo-from"));
        assert!(parse(&["--run-id", "r1", "--echo", "--echo-to"])
            .unwrap_err()
            .contains("--echo-to needs"));
    }
}
