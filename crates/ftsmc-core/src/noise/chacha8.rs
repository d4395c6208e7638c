//! ChaCha8 keystreams of up to [`STREAMS`] keys computed side by side: word for word
//! what `rand_chacha::ChaCha8Rng` draws for the same key and stream (Bernstein's
//! ChaCha with 8 rounds, 64-bit block counter in words 12–13, 64-bit stream in 14–15).
//!
//! A batch of runs draws its measurement noise from one of these: each refill computes
//! one block for every stream at once, one SIMD register per state word, where
//! `ChaCha8Rng` computes blocks stream after stream. Each stream keeps its own ring of
//! drawn words and its own block counter, so a stream's sequence does not depend on how
//! fast the others are read.

use crate::simulate::SimdLevel;

/// How many streams one [`ChaCha8Streams`] computes side by side.
pub const STREAMS: usize = 16;
/// 64-bit words one block gives.
const BLOCK_U64: usize = 8;
/// 64-bit words buffered per stream (a power of two, several blocks).
const RING: usize = 1 << RING_BITS;
const RING_BITS: u32 = 7;

/// "expand 32-byte k", the ChaCha constants.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

type Words = [u32; STREAMS];

/// Up to [`STREAMS`] ChaCha8 keystreams read as 64-bit words, each independently.
pub struct ChaCha8Streams {
    /// The block input of every stream, word-major: `input[w][s]` is word `w` of stream `s`.
    input: [Words; 16],
    /// Drawn words not yet read, per stream (`ring[s][k % RING]`).
    ring: Box<[[u64; RING]; STREAMS]>,
    /// Words read so far, per stream.
    read: [u64; STREAMS],
    /// Words drawn into the ring so far, per stream.
    written: [u64; STREAMS],
    /// The instructions the blocks are computed with.
    level: SimdLevel,
}

impl std::fmt::Debug for ChaCha8Streams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChaCha8Streams").field("read", &self.read).field("written", &self.written).field("level", &self.level).finish_non_exhaustive()
    }
}

impl ChaCha8Streams {
    /// [`STREAMS`] streams under the all-zero key, to be keyed by [`ChaCha8Streams::set`],
    /// computed with the instructions of `level` (capped to what the CPU has; the words
    /// are the same at every level).
    pub fn new(level: SimdLevel) -> Self {
        let mut input = [[0u32; STREAMS]; 16];
        for (w, c) in SIGMA.iter().enumerate() {
            input[w] = [*c; STREAMS];
        }
        let level = crate::simulate::capped(level);
        ChaCha8Streams { input, ring: Box::new([[0; RING]; STREAMS]), read: [0; STREAMS], written: [0; STREAMS], level }
    }

    /// The instructions the streams are computed with.
    pub fn level(&self) -> SimdLevel {
        self.level
    }

    /// Make stream `s` the keystream of `key` on stream `stream`, from its start
    /// (as `ChaCha8Rng::from_seed(key)` then `set_stream(stream)`).
    pub fn set(&mut self, s: usize, key: [u8; 32], stream: u64) {
        for w in 0..8 {
            self.input[4 + w][s] = u32::from_le_bytes(key[4 * w..4 * w + 4].try_into().expect("4 bytes"));
        }
        self.input[12][s] = 0;
        self.input[13][s] = 0;
        self.input[14][s] = stream as u32;
        self.input[15][s] = (stream >> 32) as u32;
        self.read[s] = 0;
        self.written[s] = 0;
    }

    /// The next 64-bit word of stream `s` (`ChaCha8Rng::next_u64`).
    #[inline(always)]
    pub fn next_u64(&mut self, s: usize) -> u64 {
        if self.read[s] == self.written[s] {
            self.refill();
        }
        let word = self.ring[s][self.read[s] as usize % RING];
        self.read[s] += 1;
        word
    }

    /// The next 64-bit word of every stream, `[next_u64(0), …, next_u64(STREAMS − 1)]`,
    /// streams 0–7 in the first register and 8–15 in the second, read with two gathers.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F (the streams' level is [`SimdLevel::Avx512`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub unsafe fn next_u64_each_avx512(&mut self) -> [core::arch::x86_64::__m512i; 2] {
        use core::arch::x86_64::*;
        // SAFETY (all): 8-lane loads and stores of 16-element arrays; every gather reads
        // `ring[s][read[s] % RING]`, in bounds.
        let (read0, read1) = unsafe { (_mm512_loadu_si512(self.read.as_ptr().cast()), _mm512_loadu_si512(self.read[8..].as_ptr().cast())) };
        let (written0, written1) = unsafe { (_mm512_loadu_si512(self.written.as_ptr().cast()), _mm512_loadu_si512(self.written[8..].as_ptr().cast())) };
        if _mm512_cmpeq_epi64_mask(read0, written0) | _mm512_cmpeq_epi64_mask(read1, written1) != 0 {
            unsafe { self.refill_avx512() }; // a stream that is empty has room, so one refill serves them all
        }
        let ring = self.ring.as_ptr().cast::<i64>();
        let wrap = _mm512_set1_epi64(RING as i64 - 1);
        let stream0 = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7);
        let (base0, base1) = (_mm512_slli_epi64::<RING_BITS>(stream0), _mm512_slli_epi64::<RING_BITS>(_mm512_add_epi64(stream0, _mm512_set1_epi64(8))));
        let words = unsafe {
            [
                _mm512_i64gather_epi64::<8>(_mm512_add_epi64(base0, _mm512_and_si512(read0, wrap)), ring),
                _mm512_i64gather_epi64::<8>(_mm512_add_epi64(base1, _mm512_and_si512(read1, wrap)), ring),
            ]
        };
        let one = _mm512_set1_epi64(1);
        unsafe {
            _mm512_storeu_si512(self.read.as_mut_ptr().cast(), _mm512_add_epi64(read0, one));
            _mm512_storeu_si512(self.read[8..].as_mut_ptr().cast(), _mm512_add_epi64(read1, one));
        }
        words
    }

    /// One block for every stream; each stream with room for it keeps it and moves its
    /// counter on, the others drop it and compute it again at a later refill.
    #[inline(never)]
    #[doc(hidden)]
    pub fn refill(&mut self) {
        let out = match self.level {
            #[cfg(target_arch = "x86_64")]
            // SAFETY (both): the level was capped to what the CPU has.
            SimdLevel::Avx512 => return unsafe { self.refill_avx512() },
            #[cfg(target_arch = "x86_64")]
            SimdLevel::Avx2 => unsafe { blocks_avx2(&self.input) },
            _ => blocks_portable(&self.input),
        };
        for s in 0..STREAMS {
            if self.written[s] - self.read[s] > (RING - BLOCK_U64) as u64 {
                continue;
            }
            let at = self.written[s] as usize % RING; // a multiple of BLOCK_U64, so the block does not wrap
            for j in 0..BLOCK_U64 {
                self.ring[s][at + j] = u64::from(out[2 * j][s]) | u64::from(out[2 * j + 1][s]) << 32;
            }
            self.written[s] += BLOCK_U64 as u64;
            let counter = (u64::from(self.input[13][s]) << 32 | u64::from(self.input[12][s])).wrapping_add(1);
            self.input[12][s] = counter as u32;
            self.input[13][s] = (counter >> 32) as u32;
        }
    }

    /// [`ChaCha8Streams::refill`] in AVX-512 registers: the blocks, then each word pair
    /// interleaved into 64-bit words and scattered into the rings that have room.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[inline(never)]
    unsafe fn refill_avx512(&mut self) {
        use core::arch::x86_64::*;
        let mut v = [_mm512_setzero_si512(); 16];
        for w in 0..16 {
            // SAFETY: `input[w]` is 16 u32.
            v[w] = unsafe { _mm512_loadu_si512(self.input[w].as_ptr().cast()) };
        }
        let counter_lo = v[12];
        let counter_hi = v[13];
        // SAFETY: AVX-512 F is enabled here.
        let out = unsafe { chacha8_block(v) };
        // `unpacklo/hi_epi32(out[2j], out[2j+1])` hold the 64-bit words of these streams:
        let order_lo = _mm512_setr_epi64(0, 1, 4, 5, 8, 9, 12, 13);
        let order_hi = _mm512_setr_epi64(2, 3, 6, 7, 10, 11, 14, 15);
        // SAFETY (all): loads and stores of 16-element arrays; each scatter writes
        // `ring[s][written[s] % RING + j]`, j < 8, in bounds (`written[s]` is a multiple of 8).
        let (read0, read1) = unsafe { (_mm512_loadu_si512(self.read.as_ptr().cast()), _mm512_loadu_si512(self.read[8..].as_ptr().cast())) };
        let (written0, written1) = unsafe { (_mm512_loadu_si512(self.written.as_ptr().cast()), _mm512_loadu_si512(self.written[8..].as_ptr().cast())) };
        let room_limit = _mm512_set1_epi64((RING - BLOCK_U64) as i64);
        let room0 = _mm512_cmple_epu64_mask(_mm512_sub_epi64(written0, read0), room_limit);
        let room1 = _mm512_cmple_epu64_mask(_mm512_sub_epi64(written1, read1), room_limit);
        let room16 = u16::from(room0) | u16::from(room1) << 8;
        // The same in the two orders, and where each stream's block goes.
        let wrap = _mm512_set1_epi64(RING as i64 - 1);
        let (read_lo, read_hi) = (_mm512_permutex2var_epi64(read0, order_lo, read1), _mm512_permutex2var_epi64(read0, order_hi, read1));
        let (written_lo, written_hi) = (_mm512_permutex2var_epi64(written0, order_lo, written1), _mm512_permutex2var_epi64(written0, order_hi, written1));
        let mask_lo = _mm512_cmple_epu64_mask(_mm512_sub_epi64(written_lo, read_lo), room_limit);
        let mask_hi = _mm512_cmple_epu64_mask(_mm512_sub_epi64(written_hi, read_hi), room_limit);
        let slot_lo = _mm512_add_epi64(_mm512_slli_epi64::<RING_BITS>(order_lo), _mm512_and_si512(written_lo, wrap));
        let slot_hi = _mm512_add_epi64(_mm512_slli_epi64::<RING_BITS>(order_hi), _mm512_and_si512(written_hi, wrap));
        let ring = self.ring.as_mut_ptr().cast::<i64>();
        for j in 0..BLOCK_U64 {
            let at = _mm512_set1_epi64(j as i64);
            let (lo, hi) = (out[2 * j], out[2 * j + 1]);
            unsafe {
                _mm512_mask_i64scatter_epi64::<8>(ring, mask_lo, _mm512_add_epi64(slot_lo, at), _mm512_unpacklo_epi32(lo, hi));
                _mm512_mask_i64scatter_epi64::<8>(ring, mask_hi, _mm512_add_epi64(slot_hi, at), _mm512_unpackhi_epi32(lo, hi));
            }
        }
        let block = _mm512_set1_epi64(BLOCK_U64 as i64);
        unsafe {
            _mm512_storeu_si512(self.written.as_mut_ptr().cast(), _mm512_mask_add_epi64(written0, room0, written0, block));
            _mm512_storeu_si512(self.written[8..].as_mut_ptr().cast(), _mm512_mask_add_epi64(written1, room1, written1, block));
        }
        // The 64-bit block counters (words 12 and 13) move on where the block was kept.
        let next_lo = _mm512_mask_add_epi32(counter_lo, room16, counter_lo, _mm512_set1_epi32(1));
        let carry = room16 & _mm512_cmpeq_epi32_mask(next_lo, _mm512_setzero_si512());
        let next_hi = _mm512_mask_add_epi32(counter_hi, carry, counter_hi, _mm512_set1_epi32(1));
        unsafe {
            _mm512_storeu_si512(self.input[12].as_mut_ptr().cast(), next_lo);
            _mm512_storeu_si512(self.input[13].as_mut_ptr().cast(), next_hi);
        }
    }
}

/// The 32-bit lane operations of the ChaCha rounds, on one stream (`u32`) or on one
/// register holding several streams' same word.
trait Lanes32: Copy {
    /// Lane-wise wrapping addition.
    unsafe fn add(self, other: Self) -> Self;
    /// Lane-wise `(self ^ other).rotate_left(R)`, `R` in {16, 12, 8, 7}.
    unsafe fn xor_rotate<const R: u32>(self, other: Self) -> Self;
}

impl Lanes32 for u32 {
    #[inline(always)]
    unsafe fn add(self, other: Self) -> Self {
        self.wrapping_add(other)
    }
    #[inline(always)]
    unsafe fn xor_rotate<const R: u32>(self, other: Self) -> Self {
        (self ^ other).rotate_left(R)
    }
}

#[cfg(target_arch = "x86_64")]
impl Lanes32 for core::arch::x86_64::__m512i {
    #[inline(always)]
    unsafe fn add(self, other: Self) -> Self {
        unsafe { core::arch::x86_64::_mm512_add_epi32(self, other) }
    }
    #[inline(always)]
    unsafe fn xor_rotate<const R: u32>(self, other: Self) -> Self {
        use core::arch::x86_64::*;
        unsafe {
            let x = _mm512_xor_si512(self, other);
            match R {
                16 => _mm512_rol_epi32::<16>(x),
                12 => _mm512_rol_epi32::<12>(x),
                8 => _mm512_rol_epi32::<8>(x),
                _ => _mm512_rol_epi32::<7>(x),
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl Lanes32 for core::arch::x86_64::__m256i {
    #[inline(always)]
    unsafe fn add(self, other: Self) -> Self {
        unsafe { core::arch::x86_64::_mm256_add_epi32(self, other) }
    }
    #[inline(always)]
    unsafe fn xor_rotate<const R: u32>(self, other: Self) -> Self {
        use core::arch::x86_64::*;
        unsafe {
            let x = _mm256_xor_si256(self, other);
            match R {
                16 => _mm256_or_si256(_mm256_slli_epi32::<16>(x), _mm256_srli_epi32::<16>(x)),
                12 => _mm256_or_si256(_mm256_slli_epi32::<12>(x), _mm256_srli_epi32::<20>(x)),
                8 => _mm256_or_si256(_mm256_slli_epi32::<8>(x), _mm256_srli_epi32::<24>(x)),
                _ => _mm256_or_si256(_mm256_slli_epi32::<7>(x), _mm256_srli_epi32::<25>(x)),
            }
        }
    }
}

/// ChaCha8's 4 double rounds on a state whose words each hold one lane per stream,
/// then the input added back (RFC 8439 §2.3, with 8 rounds).
#[inline(always)]
unsafe fn chacha8_block<V: Lanes32>(input: [V; 16]) -> [V; 16] {
    let [mut x0, mut x1, mut x2, mut x3, mut x4, mut x5, mut x6, mut x7, mut x8, mut x9, mut x10, mut x11, mut x12, mut x13, mut x14, mut x15] = input;
    macro_rules! quarter_round {
        ($a:ident, $b:ident, $c:ident, $d:ident) => {
            unsafe {
                $a = $a.add($b);
                $d = $d.xor_rotate::<16>($a);
                $c = $c.add($d);
                $b = $b.xor_rotate::<12>($c);
                $a = $a.add($b);
                $d = $d.xor_rotate::<8>($a);
                $c = $c.add($d);
                $b = $b.xor_rotate::<7>($c);
            }
        };
    }
    for _ in 0..4 {
        quarter_round!(x0, x4, x8, x12);
        quarter_round!(x1, x5, x9, x13);
        quarter_round!(x2, x6, x10, x14);
        quarter_round!(x3, x7, x11, x15);
        quarter_round!(x0, x5, x10, x15);
        quarter_round!(x1, x6, x11, x12);
        quarter_round!(x2, x7, x8, x13);
        quarter_round!(x3, x4, x9, x14);
    }
    let x = [x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15];
    // SAFETY: the lane operations need only the features of the caller's context.
    core::array::from_fn(|w| unsafe { x[w].add(input[w]) })
}

/// Every stream's block, one stream after another.
fn blocks_portable(input: &[Words; 16]) -> [Words; 16] {
    let mut out = [[0u32; STREAMS]; 16];
    for s in 0..STREAMS {
        // SAFETY: the `u32` lane operations are plain integer arithmetic.
        let block = unsafe { chacha8_block(core::array::from_fn(|w| input[w][s])) };
        for w in 0..16 {
            out[w][s] = block[w];
        }
    }
    out
}

/// Every stream's block, eight streams at a time, one AVX2 register per word.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn blocks_avx2(input: &[Words; 16]) -> [Words; 16] {
    use core::arch::x86_64::*;
    let mut out = [[0u32; STREAMS]; 16];
    for half in 0..STREAMS / 8 {
        let mut v = [_mm256_setzero_si256(); 16];
        for w in 0..16 {
            // SAFETY: `input[w][8 * half..]` holds 8 u32.
            v[w] = unsafe { _mm256_loadu_si256(input[w][8 * half..].as_ptr().cast()) };
        }
        let v = unsafe { chacha8_block(v) };
        for w in 0..16 {
            unsafe { _mm256_storeu_si256(out[w][8 * half..].as_mut_ptr().cast(), v[w]) };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{Rng, SeedableRng};

    fn key(k: u64) -> [u8; 32] {
        core::array::from_fn(|b| (k.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (b % 8 * 8)) as u8 ^ b as u8)
    }

    /// Every level, every stream, read at uneven rates (so rings fill, drop blocks and
    /// wrap): word for word `ChaCha8Rng`.
    #[test]
    fn streams_match_rand_chacha_whatever_the_reading_order() {
        for level in [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable] {
            let level = crate::simulate::capped(level);
            let mut streams = ChaCha8Streams::new(level);
            let mut reference: Vec<ChaCha8Rng> = Vec::new();
            for s in 0..STREAMS {
                let stream = if s % 3 == 0 { u64::MAX - s as u64 } else { s as u64 };
                streams.set(s, key(s as u64), stream);
                let mut rng = ChaCha8Rng::from_seed(key(s as u64));
                rng.set_stream(stream);
                reference.push(rng);
            }
            for round in 0..3000usize {
                #[cfg(target_arch = "x86_64")]
                if level == SimdLevel::Avx512 && round % 3 == 0 {
                    // Every stream's next word at once.
                    let mut words = [0u64; STREAMS];
                    // SAFETY: the level is AVX-512, capped to what the CPU has.
                    unsafe {
                        let [lo, hi] = streams.next_u64_each_avx512();
                        core::arch::x86_64::_mm512_storeu_si512(words.as_mut_ptr().cast(), lo);
                        core::arch::x86_64::_mm512_storeu_si512(words[8..].as_mut_ptr().cast(), hi);
                    }
                    for s in 0..STREAMS {
                        assert_eq!(words[s], reference[s].next_u64(), "level {level:?} stream {s} round {round}, all at once");
                    }
                }
                for s in 0..STREAMS {
                    // Stream s reads 1 + (a pseudo-random 0..=s/4) words this round.
                    let n = 1 + (round.wrapping_mul(2_654_435_761) >> (s % 7)) % (s / 4 + 1);
                    for _ in 0..n {
                        assert_eq!(streams.next_u64(s), reference[s].next_u64(), "level {level:?} stream {s} round {round}");
                    }
                }
            }
        }
    }

    /// The block counter carries from word 12 into word 13.
    #[test]
    fn block_counter_carries_into_the_high_word() {
        let mut streams = ChaCha8Streams::new(crate::simulate::simd_level());
        streams.set(0, key(1), 5);
        streams.input[12][0] = u32::MAX;
        let mut rng = ChaCha8Rng::from_seed(key(1));
        rng.set_stream(5);
        rng.set_word_pos(u128::from(u32::MAX) * 16);
        for _ in 0..3 * BLOCK_U64 {
            assert_eq!(streams.next_u64(0), rng.next_u64());
        }
    }
}
