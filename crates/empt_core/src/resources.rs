//! Memory estimates before large allocations.
//!
//! Every buffer whose size a caller controls (the recorded output of a run, an order-domain
//! grid, a spectrum) is estimated first with [`check_memory`]; a request that cannot fit is a
//! typed [`MemoryEstimate`] error giving the estimate, what is available and the way out, instead
//! of an allocation failure that aborts the process.
//!
//! The limit is the least of: the memory the system reports available (`MemAvailable` of
//! `/proc/meminfo` on Linux; 16 GiB where that cannot be read), what the process's address-space
//! limit (`ulimit -v`, `RLIMIT_AS`) leaves above its current size, and what its cgroup's memory
//! limit (`memory.max`, as a container or a batch scheduler sets) leaves above its current use;
//! or `EMPT_MEMORY_LIMIT` (bytes) when set, which is how tests and shared machines lower it.

use crate::error::MemoryEstimate;

/// Bytes a request may use: `EMPT_MEMORY_LIMIT`, else the available memory.
#[must_use]
pub fn memory_limit() -> f64 {
    if let Some(v) = std::env::var("EMPT_MEMORY_LIMIT").ok().and_then(|s| s.trim().parse::<f64>().ok()) {
        if v.is_finite() && v > 0.0 {
            return v;
        }
    }
    let mut lim = available_memory().unwrap_or(16.0 * 1073741824.0);
    for other in [address_space_left(), cgroup_left()].into_iter().flatten() {
        lim = lim.min(other);
    }
    lim.max(0.0)
}

/// The soft `RLIMIT_AS` (from `/proc/self/limits`) less the process's current size (`VmSize`).
fn address_space_left() -> Option<f64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let soft: f64 =
        limits.lines().find_map(|l| l.strip_prefix("Max address space"))?.split_whitespace().next()?.parse().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib: f64 = status.lines().find_map(|l| l.strip_prefix("VmSize:"))?.split_whitespace().next()?.parse().ok()?;
    Some(soft - kib * 1024.0)
}

/// The cgroup (v2) memory limit less the cgroup's current use.
fn cgroup_left() -> Option<f64> {
    let read = |f: &str| std::fs::read_to_string(format!("/sys/fs/cgroup/{f}")).ok();
    let max: f64 = read("memory.max")?.trim().parse().ok()?; // "max" (no limit) fails to parse
    let current: f64 = read("memory.current")?.trim().parse().ok()?;
    Some(max - current)
}

/// `MemAvailable` (bytes) from `/proc/meminfo`, where there is one.
fn available_memory() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Check that `bytes` (an estimate, computed in f64 so that it cannot overflow) fits.
///
/// # Errors
/// [`MemoryEstimate`] naming `what`, the estimate, the limit and `advice`.
pub fn check_memory(what: &str, bytes: f64, advice: &str) -> Result<(), MemoryEstimate> {
    let available = memory_limit();
    if bytes.is_finite() && bytes <= available {
        Ok(())
    } else {
        Err(MemoryEstimate { what: what.into(), bytes, available, advice: advice.into() })
    }
}

/// Bytes of `n` f64 values, as f64.
#[must_use]
pub fn f64_bytes(n: f64) -> f64 {
    n * std::mem::size_of::<f64>() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_above_the_limit_is_an_error_with_the_estimate() {
        let e = check_memory("the output", 1e30, "record fewer channels").unwrap_err();
        assert_eq!(e.bytes, 1e30);
        assert!(e.to_string().contains("record fewer channels"), "{e}");
        assert!(check_memory("x", 1024.0, "").is_ok());
        assert!(check_memory("x", f64::NAN, "").is_err());
    }
}

/// A zeroed `Vec<f64>` of length `n` whose first touch is cheap: on Linux, a buffer of 4 MiB or
/// more asks for transparent huge pages (`madvise(MADV_HUGEPAGE)`, as numpy does for its
/// arrays), so writing it costs one page fault per 2 MiB instead of one per 4 KiB. On a
/// virtual machine the faults of a fresh 8 MiB array cost as much as an FFT of it.
#[must_use]
pub fn zeroed(n: usize) -> Vec<f64> {
    let v = vec![0.0; n];
    advise_huge_pages(&v);
    v
}

/// [`zeroed`] holding a copy of `x`.
#[must_use]
pub fn copied(x: &[f64]) -> Vec<f64> {
    let mut v = zeroed(x.len());
    v.copy_from_slice(x);
    v
}

/// Ask for transparent huge pages over the whole 2 MiB pages inside `v` (a hint: contents
/// unchanged, errors ignored).
pub(crate) fn advise_huge_pages(v: &[f64]) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let bytes = std::mem::size_of_val(v);
        if bytes < 2 * HUGE {
            return;
        }
        let start = v.as_ptr() as usize;
        let (a, b) = (start.next_multiple_of(HUGE), (start + bytes) / HUGE * HUGE);
        if b > a {
            // SAFETY: [a, b) lies inside the allocation of `v`; MADV_HUGEPAGE changes how its
            // pages are backed, never their contents
            unsafe {
                libc::madvise(a as *mut libc::c_void, b - a, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}
