//! The hash weld's building blocks: key hash, front cache, vertex table, prefetch.

use glam::Vec3;

use super::position;

/// Slots of the front cache (2¹⁴ × 16 bytes = 256 KB, within L2).
const CACHE_BITS: u32 = 14;

/// A 64-bit mix of a key: bits 0..14 pick the front-cache slot, bits 14.. the table slot,
/// bits 32.. the table tag.
#[inline]
pub(super) fn mix(k: [u32; 3]) -> u64 {
    // Fold the 96 bits into 64, then the murmur3 finaliser (a bijection with full avalanche):
    // grid coordinates differ in few, structured bits, which a plain multiply does not spread.
    let mut h = (u64::from(k[0]) | (u64::from(k[1]) << 32))
        ^ u64::from(k[2]).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^ (h >> 33)
}

/// Direct-mapped memo of recent `key → id` answers of a [`VertexTable`].
pub(super) struct FrontCache {
    slots: Vec<([u32; 3], u32)>,
}

impl FrontCache {
    const EMPTY: u32 = u32::MAX;

    pub(super) fn new() -> Self {
        FrontCache {
            slots: vec![([0; 3], Self::EMPTY); 1 << CACHE_BITS],
        }
    }

    /// Whether `k` is cached.
    #[inline]
    pub(super) fn contains(&self, k: [u32; 3], h: u64) -> bool {
        let slot = &self.slots[(h as usize) & ((1 << CACHE_BITS) - 1)];
        slot.1 != Self::EMPTY && slot.0 == k
    }

    /// The cached value for `k`, or `miss()` (the table's answer), remembered.
    #[inline]
    pub(super) fn get_or(&mut self, k: [u32; 3], h: u64, miss: impl FnOnce() -> u32) -> u32 {
        let slot = &mut self.slots[(h as usize) & ((1 << CACHE_BITS) - 1)];
        if slot.1 != Self::EMPTY && slot.0 == k {
            return slot.1;
        }
        let v = miss();
        *slot = (k, v);
        v
    }
}

/// Open-addressing (linear probing) table from coordinates to vertex ids `0, 1, 2, …` in order
/// of insertion. A slot holds `tag << 32 | id`, the tag being 32 bits of the key's hash: absent
/// keys are rejected without touching `positions`, where the key of id `v` lives (it is the
/// output anyway). Load factor at most 1/2.
pub(super) struct VertexTable {
    slots: Vec<u64>,
    /// Key of each id, as the canonical position.
    pub(super) positions: Vec<Vec3>,
}

impl VertexTable {
    const EMPTY: u64 = u64::MAX;

    pub(super) fn with_expected(vertices: usize) -> Self {
        let slots = (2 * vertices).next_power_of_two().max(1024);
        VertexTable {
            slots: vec![Self::EMPTY; slots],
            positions: Vec::with_capacity(vertices),
        }
    }

    /// Bits 14.. of the hash: not the front cache's (0..14).
    #[inline]
    fn slot_in(h: u64, len: usize) -> usize {
        ((h >> 14) as usize) & (len - 1)
    }

    #[inline]
    fn tag(h: u64) -> u64 {
        h & 0xFFFF_FFFF_0000_0000
    }

    /// Starts loading the slot of hash `h` into cache, so that a lookup a few corners later
    /// does not stall on it.
    #[inline]
    pub(super) fn prefetch(&self, h: u64) {
        prefetch(&self.slots[Self::slot_in(h, self.slots.len())]);
    }

    /// The id of `k` (hash `h`) if present, the keys being `positions` (the table's own, or
    /// where they were moved).
    #[inline]
    pub(super) fn get(&self, k: [u32; 3], h: u64, positions: &[Vec3]) -> Option<u32> {
        let mask = self.slots.len() - 1;
        let mut i = Self::slot_in(h, self.slots.len());
        loop {
            let v = self.slots[i];
            if v == Self::EMPTY {
                return None;
            }
            if v & 0xFFFF_FFFF_0000_0000 == Self::tag(h) && bits(positions[v as u32 as usize]) == k
            {
                return Some(v as u32);
            }
            i = (i + 1) & mask;
        }
    }

    /// The id of `k` (hash `h`), and whether it was inserted just now.
    #[inline]
    pub(super) fn get_or_insert(&mut self, k: [u32; 3], h: u64) -> (u32, bool) {
        let mask = self.slots.len() - 1;
        let mut i = Self::slot_in(h, self.slots.len());
        loop {
            let v = self.slots[i];
            if v == Self::EMPTY {
                break;
            }
            if v & 0xFFFF_FFFF_0000_0000 == Self::tag(h)
                && bits(self.positions[v as u32 as usize]) == k
            {
                return (v as u32, false);
            }
            i = (i + 1) & mask;
        }
        if 2 * (self.positions.len() + 1) > self.slots.len() {
            self.grow();
            return self.get_or_insert(k, h);
        }
        let id = self.positions.len() as u32;
        self.slots[i] = Self::tag(h) | u64::from(id);
        self.positions.push(position(k));
        (id, true)
    }

    /// Doubles the slots and re-inserts every id.
    fn grow(&mut self) {
        self.slots = vec![Self::EMPTY; 2 * self.slots.len()];
        let mask = self.slots.len() - 1;
        for (id, &p) in self.positions.iter().enumerate() {
            let h = mix(bits(p));
            let mut i = Self::slot_in(h, self.slots.len());
            while self.slots[i] != Self::EMPTY {
                i = (i + 1) & mask;
            }
            self.slots[i] = Self::tag(h) | id as u64;
        }
    }
}

/// A hint to the CPU to fetch the cache line of `r`.
#[inline(always)]
pub(super) fn prefetch<T>(r: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of the x86_64 baseline, and a prefetch never faults and has no
    // effect beyond caching (the address is a live reference anyway).
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            (r as *const T).cast(),
        )
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// Corners looked ahead for prefetching table slots: enough to cover a memory latency.
pub(super) const PREFETCH_AHEAD: usize = 32;

/// The bit pattern of a stored (canonical) position.
#[inline]
pub(super) fn bits(p: Vec3) -> [u32; 3] {
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
}
