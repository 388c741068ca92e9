//! The memory budget of `/v1`: the bytes that in-flight requests hold (bodies as they arrive,
//! their decoded arrays, their answers) stay under a configured total, so that no mix of
//! concurrent requests within the body limit can exhaust the container's memory.
//!
//! A request reserves before it reads its body: the declared `Content-Length` times its
//! operation's measured working-memory factor ([`crate::api::pipeline::Profile`]), growing the
//! reservation chunk by chunk when the body is longer than declared (chunked, or decompressed);
//! an operation whose answer does not grow with its body (a cross product, a grid) reserves the
//! rest before it computes. A reservation that does not fit waits up to the configured time for
//! room (woken by every release), then fails: 503 with `Retry-After`. One larger than the whole
//! budget fails at once: 413. Reservations are released when the answer has been sent.
//!
//! Small reservations (at most [`SMALL_REQUEST_BYTES`]) may use the whole budget; larger ones
//! stop [`SMALL_REQUEST_HEADROOM`] short of it, so that slow senders holding large reservations
//! cannot starve the small requests (and the health checks behind the same workers).
//!
//! Anchors: Elasticsearch's in-flight-requests circuit breaker, Envoy's overload manager.

use prometheus_client::metrics::counter::Counter;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;
use tokio::sync::Notify;

/// Reservations up to this size may use the headroom kept for small requests.
pub const SMALL_REQUEST_BYTES: usize = 1 << 20;

/// The part of the budget that large reservations leave free for small ones: 1/16 of it, at
/// most 64 MiB (enough for hundreds of concurrent small requests).
pub const SMALL_REQUEST_HEADROOM: (usize, usize) = (16, 64 << 20);

/// Why a reservation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BudgetError {
    /// The request alone needs more than the whole budget (`needed`, `budget`): it can never
    /// be served (413).
    TooLarge {
        /// Bytes the request needs.
        needed: usize,
        /// The whole budget.
        budget: usize,
    },
    /// No room within the wait time (503, retryable).
    Busy {
        /// Bytes the request needs.
        needed: usize,
        /// The whole budget.
        budget: usize,
    },
}

/// Counters of the budget, exported on /metrics.
#[derive(Debug, Default)]
pub struct BudgetStats {
    /// Reservations that had to wait for room.
    pub waited: Counter,
    /// Reservations that failed for lack of room (503).
    pub shed: Counter,
}

#[derive(Debug)]
struct Inner {
    total: usize,
    headroom: usize,
    reserved: AtomicUsize,
    released: Notify,
    wait: Duration,
    stats: BudgetStats,
}

/// The shared budget: cheap to clone.
#[derive(Debug, Clone)]
pub struct MemoryBudget(Arc<Inner>);

impl MemoryBudget {
    /// A budget of `total` bytes whose reservations wait up to `wait` for room.
    pub fn new(total: usize, wait: Duration) -> Self {
        let (fraction, cap) = SMALL_REQUEST_HEADROOM;
        Self(Arc::new(Inner {
            total,
            headroom: (total / fraction).min(cap),
            reserved: AtomicUsize::new(0),
            released: Notify::new(),
            wait,
            stats: BudgetStats::default(),
        }))
    }

    /// The whole budget in bytes.
    pub fn total(&self) -> usize {
        self.0.total
    }

    /// Bytes reserved now.
    pub fn reserved(&self) -> usize {
        self.0.reserved.load(Ordering::Relaxed)
    }

    /// The counters.
    pub fn stats(&self) -> &BudgetStats {
        &self.0.stats
    }

    /// The most a reservation of `bytes` may bring the total to.
    fn ceiling(&self, bytes: usize) -> usize {
        if bytes <= SMALL_REQUEST_BYTES {
            self.0.total
        } else {
            self.0.total - self.0.headroom
        }
    }

    /// Takes `bytes` if they fit now. A large grant first makes sure that the pages the
    /// allocator keeps for reuse do not push the process past the budget: when the resident
    /// size already exceeds the whole budget, they are returned to the kernel. (jemalloc keeps
    /// freed pages to spare the next large request its page faults; under a memory limit the
    /// pages kept between grants, fragmented by requests of other sizes, would otherwise grow
    /// past it: seen as an OOM kill in a 2 GiB cgroup with twelve million-pair requests.)
    fn try_take(&self, bytes: usize, ceiling: usize) -> bool {
        let granted = self
            .0
            .reserved
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |r| {
                r.checked_add(bytes).filter(|&after| after <= ceiling)
            })
            .is_ok();
        if granted
            && bytes > SMALL_REQUEST_BYTES
            && crate::allocator::resident_bytes().is_some_and(|rss| rss > self.0.total)
        {
            crate::allocator::release_free_pages();
        }
        granted
    }

    fn give_back(&self, bytes: usize) {
        if bytes > 0 {
            self.0.reserved.fetch_sub(bytes, Ordering::AcqRel);
            self.0.released.notify_waiters();
        }
    }

    /// Takes `bytes`, waiting up to the configured time for room.
    async fn take(&self, bytes: usize) -> Result<(), BudgetError> {
        let ceiling = self.ceiling(bytes);
        let (needed, budget) = (bytes, self.0.total);
        if bytes > ceiling {
            return Err(BudgetError::TooLarge { needed, budget });
        }
        if self.try_take(bytes, ceiling) {
            return Ok(());
        }
        self.0.stats.waited.inc();
        let deadline = tokio::time::Instant::now() + self.0.wait;
        loop {
            // Registered before the retry, so that a release between the two wakes it.
            let released = self.0.released.notified();
            tokio::pin!(released);
            released.as_mut().enable();
            if self.try_take(bytes, ceiling) {
                return Ok(());
            }
            if tokio::time::timeout_at(deadline, released).await.is_err() {
                // A last look: room may have come with the deadline.
                if self.try_take(bytes, ceiling) {
                    return Ok(());
                }
                self.0.stats.shed.inc();
                return Err(BudgetError::Busy { needed, budget });
            }
        }
    }

    /// A reservation of `bytes` (0 gives an empty one, which can grow).
    ///
    /// # Errors
    /// [`BudgetError::TooLarge`] when `bytes` exceed what any reservation may hold,
    /// [`BudgetError::Busy`] when there was no room within the wait time.
    pub async fn reserve(&self, bytes: usize) -> Result<Reservation, BudgetError> {
        self.take(bytes).await?;
        Ok(Reservation {
            budget: self.clone(),
            bytes,
        })
    }
}

/// Bytes held from the budget until dropped.
#[derive(Debug)]
pub struct Reservation {
    budget: MemoryBudget,
    bytes: usize,
}

impl Reservation {
    /// The bytes held.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// Holds at least `bytes` in all, taking the difference from the budget (waiting as
    /// [`MemoryBudget::reserve`] does).
    ///
    /// # Errors
    /// As [`MemoryBudget::reserve`], for the whole new size.
    pub async fn grow_to(&mut self, bytes: usize) -> Result<(), BudgetError> {
        if bytes <= self.bytes {
            return Ok(());
        }
        let extra = bytes - self.bytes;
        let ceiling = self.budget.ceiling(bytes);
        if bytes > ceiling {
            return Err(BudgetError::TooLarge {
                needed: bytes,
                budget: self.budget.total(),
            });
        }
        self.budget.take(extra).await?;
        self.bytes = bytes;
        Ok(())
    }
}

impl Drop for Reservation {
    fn drop(&mut self) {
        self.budget.give_back(self.bytes);
    }
}

/// The default budget: `fraction` of the memory limit of the process's cgroup (v2
/// `memory.max`, v1 `memory.limit_in_bytes`, the smallest along the path to the root), else of
/// the machine's memory; with where the limit came from.
pub fn default_budget(fraction: f64) -> (usize, String) {
    let (limit, source) = match cgroup_memory_limit() {
        Some((bytes, path)) => (bytes, format!("cgroup limit {bytes} bytes ({path})")),
        None => {
            let bytes = physical_memory().unwrap_or(4 << 30);
            (bytes, format!("physical memory {bytes} bytes"))
        }
    };
    ((limit as f64 * fraction) as usize, source)
}

/// The memory limit of this process's cgroup, if one is set.
fn cgroup_memory_limit() -> Option<(usize, String)> {
    let text = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let mut best: Option<(usize, String)> = None;
    let mut consider = |bytes: Option<usize>, path: String| {
        if let Some(b) = bytes
            && best.as_ref().is_none_or(|(old, _)| b < *old)
        {
            best = Some((b, path));
        }
    };
    for line in text.lines() {
        let mut fields = line.splitn(3, ':');
        let (_, controllers, path) = (fields.next(), fields.next()?, fields.next()?);
        let (root, file) = if controllers.is_empty() {
            ("/sys/fs/cgroup", "memory.max") // v2
        } else if controllers.split(',').any(|c| c == "memory") {
            ("/sys/fs/cgroup/memory", "memory.limit_in_bytes") // v1
        } else {
            continue;
        };
        // The limit that applies is the smallest along the path to the root.
        let mut dir = std::path::PathBuf::from(root);
        dir.push(path.trim_start_matches('/'));
        loop {
            let f = dir.join(file);
            consider(read_limit(&f), f.display().to_string());
            if dir.as_os_str().len() <= root.len() || !dir.pop() {
                break;
            }
        }
    }
    best
}

/// A cgroup limit file's value; `None` for "max" or the v1 "unlimited" (near `i64::MAX`).
fn read_limit(path: &std::path::Path) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: u64 = text.trim().parse().ok()?;
    (v < 1 << 60).then(|| usize::try_from(v).ok()).flatten()
}

/// `MemTotal` of `/proc/meminfo` in bytes.
fn physical_memory() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// Parses a byte count with an optional binary or decimal unit: `1073741824`, `512MiB`,
/// `2GiB`, `1.5G`, `64M`, `800k`.
///
/// # Errors
/// A message for a string that is not such a count.
pub fn parse_bytes(text: &str) -> Result<usize, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("not a byte count: {text:?}"))?;
    let factor: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "kib" => 1024.0,
        "m" | "mb" => 1e6,
        "mib" => 1024.0 * 1024.0,
        "g" | "gb" => 1e9,
        "gib" => 1024.0 * 1024.0 * 1024.0,
        "t" | "tb" => 1e12,
        "tib" => 1024.0_f64.powi(4),
        other => return Err(format!("unknown unit {other:?} in {text:?}")),
    };
    let bytes = value * factor;
    if bytes.is_finite() && bytes >= 0.0 && bytes < usize::MAX as f64 {
        Ok(bytes as usize)
    } else {
        Err(format!("byte count out of range: {text:?}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts_read_with_their_units() {
        assert_eq!(parse_bytes("1073741824"), Ok(1 << 30));
        assert_eq!(parse_bytes("512MiB"), Ok(512 << 20));
        assert_eq!(parse_bytes("2GiB"), Ok(2 << 30));
        assert_eq!(parse_bytes("1.5G"), Ok(1_500_000_000));
        assert_eq!(parse_bytes(" 64 m "), Ok(64_000_000));
        for bad in ["", "GiB", "1.2.3", "12 parsecs", "-5", "1e400"] {
            assert!(parse_bytes(bad).is_err(), "{bad}");
        }
    }

    #[tokio::test]
    async fn reservations_add_up_to_the_budget_and_are_released_on_drop() {
        let budget = MemoryBudget::new(100 << 20, Duration::from_millis(20));
        let a = budget.reserve(40 << 20).await.unwrap();
        let mut b = budget.reserve(40 << 20).await.unwrap();
        assert_eq!(budget.reserved(), 80 << 20);
        // 100 MiB less the small-request headroom (100/16 MiB) leaves no room for 16 MiB more…
        assert_eq!(
            budget.reserve(16 << 20).await.unwrap_err(),
            BudgetError::Busy {
                needed: 16 << 20,
                budget: 100 << 20
            }
        );
        // …but a small request still fits.
        let small = budget.reserve(SMALL_REQUEST_BYTES).await.unwrap();
        assert_eq!(budget.stats().shed.get(), 1);
        drop(small);
        b.grow_to(50 << 20).await.unwrap();
        assert_eq!(budget.reserved(), 90 << 20);
        drop(a);
        drop(b);
        assert_eq!(budget.reserved(), 0);
        assert_eq!(
            budget.reserve(101 << 20).await.unwrap_err(),
            BudgetError::TooLarge {
                needed: 101 << 20,
                budget: 100 << 20
            }
        );
    }

    #[tokio::test]
    async fn a_waiting_reservation_gets_the_room_a_release_frees() {
        let budget = MemoryBudget::new(100 << 20, Duration::from_secs(5));
        let held = budget.reserve(80 << 20).await.unwrap();
        let waiter = {
            let budget = budget.clone();
            tokio::spawn(async move { budget.reserve(60 << 20).await.map(|r| r.bytes()) })
        };
        tokio::time::sleep(Duration::from_millis(50)).await;
        assert!(!waiter.is_finished(), "it waits while there is no room");
        drop(held);
        let got = tokio::time::timeout(Duration::from_secs(2), waiter)
            .await
            .expect("woken by the release")
            .unwrap();
        assert_eq!(got, Ok(60 << 20));
        assert_eq!(budget.stats().waited.get(), 1);
        assert_eq!(
            budget.reserved(),
            0,
            "the waiter's reservation was dropped with its task"
        );
    }

    #[test]
    fn the_default_budget_is_a_fraction_of_a_real_limit() {
        let (bytes, source) = default_budget(0.6);
        let physical = physical_memory().unwrap();
        assert!(bytes > 0 && bytes <= physical, "{bytes} from {source}");
        assert!(
            source.contains("cgroup") || source.contains("physical"),
            "{source}"
        );
    }
}
