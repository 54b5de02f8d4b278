//! The process-wide cache of prepared bridges: a long-lived bridge-proc (a
//! sweep's pool member, re-instantiated over the protocol) or an in-process
//! sweep builds a bridge's mesh, factor and modes once and every later
//! instance of the same bridge — and the static-reference slave — reuses them.
//!
//! Entries are keyed by the canonical text of the bridge's parameters (the
//! parsed `[bridge]` table with its defaults, relative paths resolved — the
//! solver keys that do not change the model left out by the caller) and hold
//! whatever the model prepares (`Arc<dyn Any>`). The cache keeps the most
//! recently used [`CAPACITY`] entries.

use std::any::Any;
use std::sync::{Arc, Mutex, OnceLock};

/// Entries kept.
pub const CAPACITY: usize = 6;

type Entry = (String, Arc<dyn Any + Send + Sync>);

fn store() -> &'static Mutex<Vec<Entry>> {
    static STORE: OnceLock<Mutex<Vec<Entry>>> = OnceLock::new();
    STORE.get_or_init(|| Mutex::new(Vec::new()))
}

/// The entry for `key`, built by `make` if absent (or of another type).
pub fn get_or_insert<T: Any + Send + Sync, E>(
    key: &str,
    make: impl FnOnce() -> Result<T, E>,
) -> Result<Arc<T>, E> {
    {
        let mut s = store().lock().expect("bridge cache lock");
        if let Some(i) = s.iter().position(|(k, _)| k == key) {
            let e = s.remove(i);
            s.push(e.clone());
            if let Ok(t) = e.1.downcast::<T>() {
                tracing::info!("bridge cache: reusing {}", short(key));
                return Ok(t);
            }
        }
    }
    // Built outside the lock: a long build does not block other bridges.
    let t = Arc::new(make()?);
    let mut s = store().lock().expect("bridge cache lock");
    s.retain(|(k, _)| k != key);
    s.push((key.to_owned(), t.clone()));
    while s.len() > CAPACITY {
        s.remove(0);
    }
    Ok(t)
}

/// Empties the cache (tests of the cold path).
pub fn clear() {
    store().lock().expect("bridge cache lock").clear();
}

fn short(key: &str) -> String {
    let k: String = key.chars().take(80).collect();
    if key.len() > 80 {
        format!("{k}…")
    } else {
        k
    }
}

/// The lowest `count` modes of the FE bridge `params` (a beam or a grillage),
/// solved by `solve` once per distinct bridge, mode count and `method` (the
/// eigen-solver's name: different solvers round differently) in the process.
/// The key is the whole parsed `[bridge]` table (defaults filled in) with the
/// integration keys (solver, damping, correction) left out — they do not
/// change `K` or `M`; the solve is deterministic, so a cached set is the one
/// a fresh solve would give, bit for bit.
pub fn modes<E>(
    params: &crate::params::BridgeParams,
    count: usize,
    method: &str,
    solve: impl FnOnce() -> Result<crate::modal::Modes, E>,
) -> Result<crate::modal::Modes, E> {
    let mut p = params.clone();
    p.solver = crate::params::BridgeSolver::Modal;
    p.damping_ratio = 0.0;
    p.static_correction = true;
    p.modes = 0;
    let key = format!(
        "modes:{method}:{count}:{}",
        serde_json::to_string(&p).expect("parameters serialise")
    );
    get_or_insert(&key, solve).map(|m| (*m).clone())
}
