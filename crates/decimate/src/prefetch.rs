//! Software prefetch: a hint that moves data towards the core early, never a change of results.
//!
//! The collapse loop touches a few hundred MB (corner table, quadrics, samples, the input's
//! walk surface) at scattered places in cost order, so much of its time on large meshes is
//! spent waiting for memory; a load issued early overlaps that wait with other work.

/// Asks for the cache line holding `x[i]` (nothing if `i` is out of range).
#[inline(always)]
pub(crate) fn prefetch<T>(x: &[T], i: usize) {
    if let Some(r) = x.get(i) {
        prefetch_ptr((r as *const T).cast());
    }
}

/// Asks for the cache lines of the `bytes` bytes from `x[i]` on (nothing if `i` is out of
/// range): a value larger than a line, such as a quadric.
#[inline(always)]
pub(crate) fn prefetch_span<T>(x: &[T], i: usize, bytes: usize) {
    if let Some(r) = x.get(i) {
        let p: *const u8 = (r as *const T).cast();
        let mut off = 0;
        while off < bytes {
            prefetch_ptr(p.wrapping_add(off));
            off += 64;
        }
        // The last byte may start another line.
        prefetch_ptr(p.wrapping_add(bytes.saturating_sub(1)));
    }
}

#[inline(always)]
fn prefetch_ptr(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing into the program and never faults, whatever the address.
    unsafe {
        use core::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
