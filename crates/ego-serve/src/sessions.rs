//! The store of EgoActing sessions: each holds one episode's memory on the server, so
//! the robot sends each camera frame once. At most `max_sessions` live at once; one idle
//! for `ttl` expires (a sweep and every lookup check), and its id is remembered (a
//! bounded list) so that a late step hears 410 rather than 404. Steps of one session
//! are serialised by its lock: a step that finds it taken is answered 409.

use std::collections::hash_map::RandomState;
use std::collections::{HashMap, HashSet, VecDeque};
use std::hash::BuildHasher;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use ego_context::EpisodeMemory;
use ego_qwen3vl::GenerateOptions;

/// Expired ids remembered for 410 answers.
const REMEMBERED_EXPIRED: usize = 4096;

/// One episode on the server.
#[derive(Debug)]
pub(crate) struct Session {
    pub(crate) memory: EpisodeMemory,
    /// Sampling for every step; its `seed` is the episode's, each step derives its own.
    pub(crate) options: GenerateOptions,
    pub(crate) steps: u64,
    /// The last frame committed and its answer: a client that resends it (its answer
    /// was lost on the way) gets the same answer, and the frame is not added twice.
    pub(crate) last: Option<Committed>,
}

/// A committed frame (see [`Session::last`]).
#[derive(Debug, Clone)]
pub(crate) struct Committed {
    /// Its index in the session.
    pub(crate) frame: usize,
    /// Its `X-Frame-Time`.
    pub(crate) time: f64,
    /// The step's answer; `None` for a frame only recorded.
    pub(crate) answer: Option<serde_json::Value>,
}

/// A live session and when it was last used.
#[derive(Debug)]
pub(crate) struct Slot {
    pub(crate) session: tokio::sync::Mutex<Session>,
    last_used: Mutex<Instant>,
}

impl Slot {
    pub(crate) fn touch(&self) {
        *lock(&self.last_used) = Instant::now();
    }

    fn idle(&self) -> Duration {
        lock(&self.last_used).elapsed()
    }
}

/// What a lookup found.
pub(crate) enum Lookup {
    Live(Arc<Slot>),
    Expired,
    Unknown,
}

/// Why a session was not opened.
pub(crate) struct Full {
    /// Seconds until the most idle session expires.
    pub(crate) retry_after_s: u64,
}

#[derive(Default)]
struct Ended {
    order: VecDeque<String>,
    ids: HashSet<String>,
}

/// The live sessions.
pub(crate) struct Sessions {
    live: Mutex<HashMap<String, Arc<Slot>>>,
    expired: Mutex<Ended>,
    pub(crate) ttl: Duration,
    pub(crate) max: usize,
    counter: AtomicU64,
    hasher: RandomState,
}

/// A poisoned lock only means another request panicked mid-update of a map whose every
/// state is valid; go on with it.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Sessions {
    pub(crate) fn new(ttl: Duration, max: usize) -> Sessions {
        Sessions {
            live: Mutex::new(HashMap::new()),
            expired: Mutex::new(Ended::default()),
            ttl,
            max,
            counter: AtomicU64::new(0),
            hasher: RandomState::new(),
        }
    }

    /// A fresh id: 128 bits from the process's random hash keys (unguessable enough to
    /// keep sessions apart, not a secret to authenticate with).
    fn new_id(&self) -> String {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let a = self.hasher.hash_one((n, 0u8));
        let b = self.hasher.hash_one((n, 1u8));
        format!("sess-{a:016x}{b:016x}")
    }

    /// Opens `session`; its id.
    pub(crate) fn open(&self, session: Session) -> Result<String, Full> {
        self.sweep();
        let mut live = lock(&self.live);
        if live.len() >= self.max {
            let most_idle = live.values().map(|s| s.idle()).max().unwrap_or_default();
            let left = self.ttl.saturating_sub(most_idle).as_secs_f64().ceil();
            return Err(Full {
                retry_after_s: (left as u64).max(1),
            });
        }
        let id = self.new_id();
        let slot = Arc::new(Slot {
            session: tokio::sync::Mutex::new(session),
            last_used: Mutex::new(Instant::now()),
        });
        live.insert(id.clone(), slot);
        Ok(id)
    }

    /// The session `id`, expiring it first if it has been idle too long.
    pub(crate) fn get(&self, id: &str) -> Lookup {
        let slot = lock(&self.live).get(id).cloned();
        match slot {
            Some(s) if s.idle() <= self.ttl || s.session.try_lock().is_err() => Lookup::Live(s),
            Some(s) => {
                // Kept only while it is still in the map: a sweep may have taken it.
                if self.expire(id) || !lock(&self.live).contains_key(id) {
                    Lookup::Expired
                } else {
                    Lookup::Live(s)
                }
            }
            None if lock(&self.expired).ids.contains(id) => Lookup::Expired,
            None => Lookup::Unknown,
        }
    }

    /// Ends `id`; whether it was live.
    pub(crate) fn close(&self, id: &str) -> bool {
        lock(&self.live).remove(id).is_some()
    }

    /// Seconds until `slot` expires if left idle.
    pub(crate) fn expires_in(&self, slot: &Slot) -> u64 {
        self.ttl.saturating_sub(slot.idle()).as_secs()
    }

    /// Expires `id` if it is still idle past the ttl and no step holds it, checked under
    /// the map's lock: a step that took the session since the caller looked keeps it.
    /// Whether it did.
    fn expire(&self, id: &str) -> bool {
        {
            let mut live = lock(&self.live);
            let stale = live
                .get(id)
                .is_some_and(|s| s.idle() > self.ttl && s.session.try_lock().is_ok());
            if !stale {
                return false;
            }
            live.remove(id);
        }
        let mut ended = lock(&self.expired);
        if ended.ids.insert(id.to_string()) {
            ended.order.push_back(id.to_string());
        }
        while ended.order.len() > REMEMBERED_EXPIRED {
            if let Some(old) = ended.order.pop_front() {
                ended.ids.remove(&old);
            }
        }
        true
    }

    /// Expires every session idle past the ttl (one whose step is running is not idle).
    pub(crate) fn sweep(&self) {
        let stale: Vec<String> = lock(&self.live)
            .iter()
            .filter(|(_, s)| s.idle() > self.ttl && s.session.try_lock().is_ok())
            .map(|(id, _)| id.clone())
            .collect();
        for id in stale {
            if self.expire(&id) {
                tracing::debug!(%id, "session expired");
            }
        }
    }
}
