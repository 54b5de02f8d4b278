//! Which receivers of a run are blocked, so that a sender notifies only them.
//!
//! Why: an iceoryx2 event notification is a `sendto` on a Unix datagram
//! socket, and every datagram a polling receiver never waited for is left in
//! its socket for a later blocking wait to drain (`fcntl`, `setsockopt`,
//! `recvfrom`, then a spurious wake-up). In a coupling iteration nearly every
//! message is found by a receiver that is still polling, so those system calls
//! were most of a hand-off's cost (profile of `quickstart.toml` over shm: the
//! socket's send, drain and wake-up paths ahead of the models' own work).
//!
//! Each run has one page of shared memory, `/dev/shm/<run>_doorbell` (removed
//! with the run's other files), holding for every event a count of receivers
//! about to block or blocked on it and a wake-up sequence word. A receiver
//! raises the count *before* its last poll of the subscriber, reads the
//! sequence word, polls, and blocks with a `futex` wait on that word (shared
//! across processes: the page is one mapping of one file) until the word
//! changes or a slice ends; it lowers the count when it has its message. A
//! sender publishes its sample, then reads the count behind a sequentially
//! consistent fence and only if it is non-zero bumps the word and wakes the
//! futex. Of the two (receiver: raise, fence, read word, poll; sender:
//! publish, fence, read count) one sees the other's write (the store-buffer
//! litmus with two `SeqCst` fences), and a bump between the receiver's read
//! of the word and its wait makes the wait return at once: no wake-up is lost.
//! A receiver also blocks only in slices ([`super::WaitPolicy::slice`]) and
//! polls after each, so even a lost wake-up would cost one slice, never a
//! hang.
//!
//! Why a futex and not the iceoryx2 event: a blocked hand-off through the
//! event costs the sender a `sendto` and the receiver `fcntl`, `setsockopt`
//! and `recvfrom` around its wait, against one `futex` call on each side.
//!
//! A process that cannot map the page (no `/dev/shm`) notifies every message
//! through the iceoryx2 event and blocks on its listener, as before protocol
//! version 10.

use std::fs::OpenOptions;
use std::path::PathBuf;
use std::sync::atomic::{fence, AtomicU32, Ordering};
use std::time::Duration;

/// Slots in the page; an event's slot is a hash of its name, so two events
/// of a run share one only by a collision, which costs a needless wake-up,
/// nothing else.
const SLOTS: usize = 512;
/// Per slot: the count of announced receivers and the wake-up sequence word.
const SLOT_WORDS: usize = 2;
const BYTES: u64 = (SLOTS * SLOT_WORDS * std::mem::size_of::<AtomicU32>()) as u64;

/// The run's doorbell page, mapped in this process.
pub(crate) struct Doorbell {
    map: memmap2::MmapRaw,
}

impl std::fmt::Debug for Doorbell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Doorbell").finish_non_exhaustive()
    }
}

/// One event's slot in a [`Doorbell`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Slot(usize);

impl Slot {
    /// The slot of the event of `role`'s `kind` service (`request`, `reply`,
    /// `ping`, `pong`): FNV-1a of `role/kind`.
    pub(crate) fn of(role: &str, kind: &str) -> Self {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in role
            .bytes()
            .chain(std::iter::once(b'/'))
            .chain(kind.bytes())
        {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        Self((h % SLOTS as u64) as usize)
    }
}

/// Path of a run's doorbell page.
pub(crate) fn path(run_id: &str) -> PathBuf {
    PathBuf::from("/dev/shm").join(format!("{}doorbell", super::shm_prefix(run_id)))
}

impl Doorbell {
    /// Maps run `run_id`'s page, creating it (zeroed) if this process is the
    /// first; `None` if it cannot (the caller then always notifies).
    pub(crate) fn open(run_id: &str) -> Option<Self> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path(run_id))
            .ok()?;
        // Every opener extends a short file to the same length (zero-filled);
        // nobody ever shrinks it, so concurrent openers agree.
        if file.metadata().ok()?.len() < BYTES {
            file.set_len(BYTES).ok()?;
        }
        let map = memmap2::MmapOptions::new()
            .len(BYTES as usize)
            .map_raw(&file)
            .ok()?;
        Some(Self { map })
    }

    fn word(&self, slot: Slot, k: usize) -> &AtomicU32 {
        debug_assert!(slot.0 < SLOTS && k < SLOT_WORDS);
        // SAFETY: the mapping is `BYTES` long, page aligned and lives as long
        // as `self`; slot < SLOTS and k < SLOT_WORDS keep the word inside it;
        // other processes touch these bytes only through atomics (and the
        // kernel's futex calls) as well.
        unsafe {
            &*self
                .map
                .as_ptr()
                .cast::<AtomicU32>()
                .add(slot.0 * SLOT_WORDS + k)
        }
    }

    fn waiters(&self, slot: Slot) -> &AtomicU32 {
        self.word(slot, 0)
    }

    fn sequence(&self, slot: Slot) -> &AtomicU32 {
        self.word(slot, 1)
    }

    /// Announces a receiver about to block on `slot`'s event; the guard
    /// withdraws it. Between this and each blocking wait, read
    /// [`Announced::ticket`] and then poll the subscriber.
    pub(crate) fn announce(&self, slot: Slot) -> Announced<'_> {
        self.waiters(slot).fetch_add(1, Ordering::SeqCst);
        fence(Ordering::SeqCst);
        Announced {
            waiters: self.waiters(slot),
            sequence: self.sequence(slot),
        }
    }

    /// After a sample was published: does a receiver of `slot`'s event need
    /// waking?
    pub(crate) fn has_waiter(&self, slot: Slot) -> bool {
        fence(Ordering::SeqCst);
        self.waiters(slot).load(Ordering::Relaxed) != 0
    }

    /// Wakes every receiver blocked on `slot`'s event (after
    /// [`Doorbell::has_waiter`], or unconditionally).
    pub(crate) fn wake(&self, slot: Slot) {
        let word = self.sequence(slot);
        word.fetch_add(1, Ordering::SeqCst);
        futex::wake(word);
    }

    /// Publish-side helper: wakes `slot`'s receivers if any announced.
    pub(crate) fn ring(&self, slot: Slot) {
        if self.has_waiter(slot) {
            self.wake(slot);
        }
    }
}

/// A receiver's announcement ([`Doorbell::announce`]), withdrawn on drop.
#[derive(Debug)]
pub(crate) struct Announced<'a> {
    waiters: &'a AtomicU32,
    sequence: &'a AtomicU32,
}

impl Announced<'_> {
    /// The wake-up word's value, read before the poll that precedes a wait.
    pub(crate) fn ticket(&self) -> u32 {
        self.sequence.load(Ordering::SeqCst)
    }

    /// Blocks until the word differs from `ticket`, a wake-up, a signal or
    /// `slice`, whichever comes first (the caller polls again either way).
    pub(crate) fn wait(&self, ticket: u32, slice: Duration) {
        futex::wait(self.sequence, ticket, slice);
    }
}

impl Drop for Announced<'_> {
    fn drop(&mut self) {
        self.waiters.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The two `futex(2)` operations used, on a word in shared memory (not
/// `FUTEX_PRIVATE_FLAG`: the waiters are other processes).
mod futex {
    use std::sync::atomic::AtomicU32;
    use std::time::Duration;

    pub(super) fn wait(word: &AtomicU32, expected: u32, timeout: Duration) {
        let ts = libc::timespec {
            tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: `word` is a valid, aligned u32 for the duration of the call;
        // FUTEX_WAIT only reads it; the timeout is a valid relative timespec.
        // The result (woken, value changed, timed out, interrupted) is not
        // needed: the caller polls its subscriber after any of them.
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                word.as_ptr(),
                libc::FUTEX_WAIT,
                expected,
                &ts as *const libc::timespec,
                std::ptr::null::<u32>(),
                0u32,
            );
        }
    }

    pub(super) fn wake(word: &AtomicU32) {
        // SAFETY: as above; FUTEX_WAKE does not access the word's memory
        // beyond identifying it.
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                word.as_ptr(),
                libc::FUTEX_WAKE,
                i32::MAX,
                std::ptr::null::<libc::timespec>(),
                std::ptr::null::<u32>(),
                0u32,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_announcement_is_seen_by_another_mapping_until_withdrawn() {
        let run = format!("vbitestdoorbell{}", std::process::id());
        let (Some(receiver), Some(sender)) = (Doorbell::open(&run), Doorbell::open(&run)) else {
            panic!("cannot map {}", path(&run).display());
        };
        let slot = Slot::of("bridge", "reply");
        let other = Slot::of("vehicle", "reply");
        assert_ne!(slot, other);
        assert!(!sender.has_waiter(slot));
        {
            let _a = receiver.announce(slot);
            assert!(sender.has_waiter(slot));
            assert!(!sender.has_waiter(other));
            let _b = receiver.announce(slot);
            assert!(sender.has_waiter(slot));
        }
        assert!(!sender.has_waiter(slot));
        std::fs::remove_file(path(&run)).expect("remove the test page");
    }

    #[test]
    fn a_blocked_receiver_is_woken_by_a_ring_from_another_mapping() {
        use std::sync::atomic::AtomicBool;
        use std::sync::Arc;
        use std::time::Instant;
        let run = format!("vbitestdoorbellwake{}", std::process::id());
        let receiver = Doorbell::open(&run).expect("map");
        let sender = Doorbell::open(&run).expect("map");
        let slot = Slot::of("vehicle", "request");
        let message = Arc::new(AtomicBool::new(false));
        let published = message.clone();
        let t = std::thread::spawn(move || {
            // Publish once the receiver has announced, then ring.
            while !sender.has_waiter(slot) {
                std::thread::yield_now();
            }
            std::thread::sleep(Duration::from_millis(20));
            published.store(true, Ordering::SeqCst);
            sender.ring(slot);
        });
        let started = Instant::now();
        let a = receiver.announce(slot);
        let mut slices = 0;
        loop {
            let ticket = a.ticket();
            if message.load(Ordering::SeqCst) {
                break;
            }
            // A slice far longer than the test: only the ring ends it early.
            a.wait(ticket, Duration::from_secs(5));
            slices += 1;
        }
        drop(a);
        let waited = started.elapsed();
        t.join().expect("sender");
        assert!(slices >= 1);
        assert!(waited < Duration::from_secs(4), "woken after {waited:?}");
        std::fs::remove_file(path(&run)).expect("remove the test page");
    }

    #[test]
    fn the_protocol_events_have_distinct_slots() {
        let names = [
            ("vehicle", "request"),
            ("vehicle", "reply"),
            ("bridge", "request"),
            ("bridge", "reply"),
            ("echo", "ping"),
            ("echo", "pong"),
            ("echo", super::super::ECHO_RING_MIDDLE),
        ];
        let slots: std::collections::BTreeSet<_> =
            names.iter().map(|(r, k)| Slot::of(r, k).0).collect();
        assert_eq!(slots.len(), names.len());
    }
}
