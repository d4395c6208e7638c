//! Sixteen ChaCha8 keystreams computed side by side in AVX-512 registers: word for word
//! what `rand_chacha::ChaCha8Rng` draws for the same key and stream (Bernstein's ChaCha
//! with 8 rounds, RFC 8439's quarter round, 64-bit block counter in words 12–13, 64-bit
//! stream in words 14–15).
//!
//! Each eight runs of a batch draw their measurement noise (two channels each) from one
//! of these: each refill computes one block of every stream at once, one register per state
//! word, where `ChaCha8Rng` computes blocks stream after stream. Each stream keeps its own
//! ring of drawn words and its own block counter, so a stream's sequence does not depend
//! on how fast the others are read. Without AVX-512 the batch draws from one
//! `ChaCha8Rng` per stream instead ([`super::NoiseLanes`]); the numbers are the same.

use core::arch::x86_64::*;

use super::ziggurat;
use crate::lanes::SimdLevel;

/// How many streams one [`ChaCha8Streams`] computes side by side.
pub const STREAMS: usize = 16;
/// 64-bit words one block gives.
const BLOCK_U64: usize = 8;
/// 64-bit words buffered per stream: a power of two, several blocks (streams drift
/// apart by the ziggurat's rare extra words, and one refill serves them all).
const RING: usize = 1 << RING_BITS;
const RING_BITS: u32 = 7;

/// "expand 32-byte k", the ChaCha constants.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// Sixteen ChaCha8 keystreams read as 64-bit words, each independently.
///
/// Exists only where the CPU has AVX-512 F ([`ChaCha8Streams::new`]), which is what makes
/// its methods safe to call.
pub struct ChaCha8Streams {
    /// The block input of every stream, word-major: `input[w][s]` is word `w` of stream `s`.
    input: [[u32; STREAMS]; 16],
    /// Drawn words not yet read, per stream (`ring[s][k % RING]`).
    ring: Box<[[u64; RING]; STREAMS]>,
    /// Words read so far, per stream.
    read: [u64; STREAMS],
    /// Words drawn into the ring so far, per stream (a multiple of [`BLOCK_U64`]).
    written: [u64; STREAMS],
}

impl std::fmt::Debug for ChaCha8Streams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChaCha8Streams").field("read", &self.read).field("written", &self.written).finish_non_exhaustive()
    }
}

impl ChaCha8Streams {
    /// Sixteen streams under the all-zero key, to be keyed by [`ChaCha8Streams::set`];
    /// `None` unless `level`, capped to this CPU, is AVX-512.
    pub fn new(level: SimdLevel) -> Option<Self> {
        if level.capped() != SimdLevel::Avx512 {
            return None;
        }
        let mut input = [[0u32; STREAMS]; 16];
        for (w, c) in SIGMA.iter().enumerate() {
            input[w] = [*c; STREAMS];
        }
        Some(ChaCha8Streams { input, ring: Box::new([[0; RING]; STREAMS]), read: [0; STREAMS], written: [0; STREAMS] })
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
            // SAFETY: `new` checked the CPU has AVX-512 F.
            unsafe { self.refill() };
        }
        let word = self.ring[s][self.read[s] as usize % RING];
        self.read[s] += 1;
        word
    }

    /// The next 64-bit word of every stream, `[next_u64(0), …, next_u64(15)]`, streams
    /// 0–7 in the first register and 8–15 in the second, read with two gathers.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn next_u64_each_avx512(&mut self) -> [__m512i; 2] {
        // SAFETY (all): 8-lane loads and stores of 16-element arrays; every gather reads
        // `ring[s][read[s] % RING]`, in bounds.
        let (read0, read1) = unsafe { (_mm512_loadu_si512(self.read.as_ptr().cast()), _mm512_loadu_si512(self.read[8..].as_ptr().cast())) };
        let (written0, written1) =
            unsafe { (_mm512_loadu_si512(self.written.as_ptr().cast()), _mm512_loadu_si512(self.written[8..].as_ptr().cast())) };
        if _mm512_cmpeq_epi64_mask(read0, written0) | _mm512_cmpeq_epi64_mask(read1, written1) != 0 {
            unsafe { self.refill() }; // a stream that is empty has room, so one refill serves them all
        }
        let ring = self.ring.as_ptr().cast::<i64>();
        let wrap = _mm512_set1_epi64(RING as i64 - 1);
        let stream0 = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7);
        let (base0, base1) =
            (_mm512_slli_epi64::<RING_BITS>(stream0), _mm512_slli_epi64::<RING_BITS>(_mm512_add_epi64(stream0, _mm512_set1_epi64(8))));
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

    /// The next N(0,1) number of every stream, `ziggurat::standard_normal` on each: the
    /// first words' test vectorised (all sixteen pass it 85 % of the time) with the same
    /// IEEE operations in the same order, the rare rest word by word; so the same numbers.
    #[inline(always)]
    pub fn next_normals(&mut self) -> [f64; STREAMS] {
        // SAFETY: `new` checked the CPU has AVX-512 F and DQ (the batch level).
        unsafe { self.next_normals_avx512() }
    }

    #[target_feature(enable = "avx512f,avx512dq")]
    #[inline]
    unsafe fn next_normals_avx512(&mut self) -> [f64; STREAMS] {
        let z = ziggurat::table();
        // SAFETY: AVX-512 F, as this function's.
        let first = unsafe { self.next_u64_each_avx512() };
        let mut normals = [0.0; STREAMS];
        for (half, bits) in first.into_iter().enumerate() {
            let layer = _mm512_and_si512(bits, _mm512_set1_epi64(0x7f));
            // uniform(bits) = (bits >> 11) as f64 · 2⁻⁵³, then u = 2·uniform − 1, as in `standard_normal`.
            let uniform = _mm512_mul_pd(_mm512_cvtepu64_pd(_mm512_srli_epi64::<11>(bits)), _mm512_set1_pd(1.0 / (1u64 << 53) as f64));
            let u = _mm512_sub_pd(_mm512_mul_pd(_mm512_set1_pd(2.0), uniform), _mm512_set1_pd(1.0));
            // SAFETY (all): gathers at layers < 128 of 128- and 129-entry tables; 8-lane stores into 8-element arrays.
            let ratio = unsafe { _mm512_i64gather_pd::<8>(layer, z.ratio.as_ptr()) };
            let x = unsafe { _mm512_i64gather_pd::<8>(layer, z.x.as_ptr()) };
            let accepted = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(_mm512_abs_pd(u), ratio);
            unsafe { _mm512_storeu_pd(normals[8 * half..].as_mut_ptr(), _mm512_mul_pd(u, x)) };
            if accepted != 0xff {
                let (mut layers, mut us) = ([0u64; 8], [0.0; 8]);
                unsafe {
                    _mm512_storeu_si512(layers.as_mut_ptr().cast(), layer);
                    _mm512_storeu_pd(us.as_mut_ptr(), u);
                }
                for j in (0..8).filter(|j| accepted >> j & 1 == 0) {
                    let s = 8 * half + j;
                    normals[s] = ziggurat::rejected(&mut || self.next_u64(s), layers[j] as usize, us[j]);
                }
            }
        }
        normals
    }

    /// One block of every stream; each stream with room for it keeps it and moves its
    /// counter on, the others drop it and compute it again at a later refill. The word
    /// pairs are interleaved into 64-bit words in registers and scattered into the rings.
    #[target_feature(enable = "avx512f")]
    #[inline(never)]
    unsafe fn refill(&mut self) {
        let mut v = [_mm512_setzero_si512(); 16];
        #[allow(clippy::needless_range_loop)] // one load per state word, as the block function reads them
        for w in 0..16 {
            // SAFETY: `input[w]` is 16 u32.
            v[w] = unsafe { _mm512_loadu_si512(self.input[w].as_ptr().cast()) };
        }
        let (counter_lo, counter_hi) = (v[12], v[13]);
        let out = chacha8_block(v);
        // `unpacklo/hi_epi32(out[2j], out[2j+1])` hold the 64-bit words of these streams:
        let order_lo = _mm512_setr_epi64(0, 1, 4, 5, 8, 9, 12, 13);
        let order_hi = _mm512_setr_epi64(2, 3, 6, 7, 10, 11, 14, 15);
        // SAFETY (all): loads and stores of 16-element arrays; each scatter writes
        // `ring[s][written[s] % RING + j]`, j < 8, in bounds (`written[s]` is a multiple of 8).
        let (read0, read1) = unsafe { (_mm512_loadu_si512(self.read.as_ptr().cast()), _mm512_loadu_si512(self.read[8..].as_ptr().cast())) };
        let (written0, written1) =
            unsafe { (_mm512_loadu_si512(self.written.as_ptr().cast()), _mm512_loadu_si512(self.written[8..].as_ptr().cast())) };
        let room_limit = _mm512_set1_epi64((RING - BLOCK_U64) as i64);
        let room0 = _mm512_cmple_epu64_mask(_mm512_sub_epi64(written0, read0), room_limit);
        let room1 = _mm512_cmple_epu64_mask(_mm512_sub_epi64(written1, read1), room_limit);
        let room16 = u16::from(room0) | u16::from(room1) << 8;
        // The same in the two orders, and where each stream's block goes.
        let wrap = _mm512_set1_epi64(RING as i64 - 1);
        let (read_lo, read_hi) = (_mm512_permutex2var_epi64(read0, order_lo, read1), _mm512_permutex2var_epi64(read0, order_hi, read1));
        let (written_lo, written_hi) =
            (_mm512_permutex2var_epi64(written0, order_lo, written1), _mm512_permutex2var_epi64(written0, order_hi, written1));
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

/// ChaCha8's 4 double rounds on sixteen streams' states, one register per word, then
/// the input added back (RFC 8439 §2.3, with 8 rounds).
#[target_feature(enable = "avx512f")]
#[inline]
fn chacha8_block(input: [__m512i; 16]) -> [__m512i; 16] {
    let [mut x0, mut x1, mut x2, mut x3, mut x4, mut x5, mut x6, mut x7, mut x8, mut x9, mut x10, mut x11, mut x12, mut x13, mut x14, mut x15] =
        input;
    macro_rules! quarter_round {
        ($a:ident, $b:ident, $c:ident, $d:ident) => {
            $a = _mm512_add_epi32($a, $b);
            $d = _mm512_rol_epi32::<16>(_mm512_xor_si512($d, $a));
            $c = _mm512_add_epi32($c, $d);
            $b = _mm512_rol_epi32::<12>(_mm512_xor_si512($b, $c));
            $a = _mm512_add_epi32($a, $b);
            $d = _mm512_rol_epi32::<8>(_mm512_xor_si512($d, $a));
            $c = _mm512_add_epi32($c, $d);
            $b = _mm512_rol_epi32::<7>(_mm512_xor_si512($b, $c));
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
    let mut out = x;
    for w in 0..16 {
        out[w] = _mm512_add_epi32(x[w], input[w]);
    }
    out
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // tests index several arrays by one lane
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_core::{Rng, SeedableRng};

    fn key(k: u64) -> [u8; 32] {
        core::array::from_fn(|b| (k.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (b % 8 * 8)) as u8 ^ b as u8)
    }

    /// Every stream, read one word at a time at uneven rates (so rings fill, drop blocks
    /// and wrap) and all at once: word for word `ChaCha8Rng`.
    #[test]
    #[cfg_attr(not(host_avx512), ignore = "this CPU has no AVX-512 (or FTSMC_SIMD caps it)")]
    fn streams_match_rand_chacha_whatever_the_reading_order() {
        let mut streams = ChaCha8Streams::new(SimdLevel::Avx512).expect("an AVX-512 CPU (build.rs found one)");
        let mut reference: Vec<ChaCha8Rng> = Vec::new();
        for s in 0..STREAMS {
            let stream = if s % 3 == 0 { u64::MAX - s as u64 } else { s as u64 };
            streams.set(s, key(s as u64), stream);
            let mut rng = ChaCha8Rng::from_seed(key(s as u64));
            rng.set_stream(stream);
            reference.push(rng);
        }
        let mut dropped = 0;
        for round in 0..3000usize {
            if round % 3 == 0 {
                let mut words = [0u64; STREAMS];
                // SAFETY: a CPU with AVX-512 (`new`); 8-lane stores into a 16-element array.
                unsafe {
                    let [lo, hi] = streams.next_u64_each_avx512();
                    _mm512_storeu_si512(words.as_mut_ptr().cast(), lo);
                    _mm512_storeu_si512(words[8..].as_mut_ptr().cast(), hi);
                }
                for s in 0..STREAMS {
                    assert_eq!(words[s], reference[s].next_u64(), "stream {s} round {round}, all at once");
                }
            }
            for s in 0..STREAMS {
                // Stream s reads 1 + (a pseudo-random 0..=s/4) words this round.
                let n = 1 + (round.wrapping_mul(2_654_435_761) >> (s % 7)) % (s / 4 + 1);
                for _ in 0..n {
                    assert_eq!(streams.next_u64(s), reference[s].next_u64(), "stream {s} round {round}");
                }
            }
            dropped += usize::from(streams.written[0] - streams.read[0] > (RING - BLOCK_U64) as u64);
        }
        assert!(dropped > 0, "the slowest stream's ring filled up at some point");
    }

    /// The block counter carries from word 12 into word 13.
    #[test]
    #[cfg_attr(not(host_avx512), ignore = "this CPU has no AVX-512 (or FTSMC_SIMD caps it)")]
    fn block_counter_carries_into_the_high_word() {
        let mut streams = ChaCha8Streams::new(SimdLevel::Avx512).expect("an AVX-512 CPU (build.rs found one)");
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
