//! Sixteen ChaCha8 keystreams computed side by side in AVX-512 registers: word for word
//! what `rand_chacha::ChaCha8Rng` draws for the same key and stream (Bernstein's ChaCha
//! with 8 rounds, RFC 8439's quarter round, 64-bit block counter in words 12–13, 64-bit
//! stream in words 14–15).
//!
//! Each eight runs of a batch draw their measurement noise (two channels each) from one
//! of these. The Box–Muller transform ([`super::box_muller`]) reads exactly two words
//! per pair of samples, so the sixteen streams are read in lockstep: each refill computes
//! one block of every stream at once, one register per state word, and keeps its eight
//! words word-major (`block[j][s]`), ready for 8-lane loads. Without AVX-512 the batch
//! draws from one `ChaCha8Rng` per stream instead ([`super::NoiseLanes`]); the words are
//! the same.

use core::arch::x86_64::*;

use crate::lanes::SimdLevel;

/// How many streams one [`ChaCha8Streams`] computes side by side.
pub const STREAMS: usize = 16;
/// 64-bit words one block gives.
const BLOCK_U64: usize = 8;

/// "expand 32-byte k", the ChaCha constants.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// Sixteen ChaCha8 keystreams read in lockstep, two 64-bit words of each at a time.
///
/// Exists only where the CPU has AVX-512 F ([`ChaCha8Streams::new`]), which is what makes
/// its methods safe to call.
pub struct ChaCha8Streams {
    /// The block input of every stream, word-major: `input[w][s]` is word `w` of stream `s`.
    input: [[u32; STREAMS]; 16],
    /// The current block's 64-bit words, word-major: `block[j][s]` is word `j` of stream `s`.
    block: [[u64; STREAMS]; BLOCK_U64],
    /// Words of `block` read so far (even; [`BLOCK_U64`] when it is used up).
    read: usize,
}

impl std::fmt::Debug for ChaCha8Streams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChaCha8Streams").field("read", &self.read).finish_non_exhaustive()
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
        Some(ChaCha8Streams { input, block: [[0; STREAMS]; BLOCK_U64], read: BLOCK_U64 })
    }

    /// Make stream `s` the keystream of `key` on stream `stream`, from its start (as
    /// `ChaCha8Rng::from_seed(key)` then `set_stream(stream)`). Set every stream before
    /// the first read: they are read in lockstep.
    pub fn set(&mut self, s: usize, key: [u8; 32], stream: u64) {
        assert!(self.read == BLOCK_U64 && self.input[12].iter().all(|&c| c == 0), "streams are set before they are read");
        for w in 0..8 {
            self.input[4 + w][s] = u32::from_le_bytes(key[4 * w..4 * w + 4].try_into().expect("4 bytes"));
        }
        self.input[14][s] = stream as u32;
        self.input[15][s] = (stream >> 32) as u32;
    }

    /// The next two 64-bit words of every stream: `(first[s], second[s])` are stream `s`'s.
    #[inline(always)]
    pub fn next_two_words(&mut self) -> (&[u64; STREAMS], &[u64; STREAMS]) {
        if self.read == BLOCK_U64 {
            // SAFETY: `new` checked the CPU has AVX-512 F.
            unsafe { self.refill() };
            self.read = 0;
        }
        let at = self.read;
        self.read += 2;
        (&self.block[at], &self.block[at + 1])
    }

    /// The next block of every stream, into `block` word-major; every counter moves on.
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
        // unpacklo/hi_epi32(out[2j], out[2j+1]) hold the 64-bit words j of streams
        // (0 1 4 5 8 9 12 13) and (2 3 6 7 10 11 14 15); two permutes put them in order.
        let first_half = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
        let second_half = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
        for j in 0..BLOCK_U64 {
            let (lo, hi) = (_mm512_unpacklo_epi32(out[2 * j], out[2 * j + 1]), _mm512_unpackhi_epi32(out[2 * j], out[2 * j + 1]));
            // SAFETY: 8-lane stores into the two halves of a 16-element array.
            unsafe {
                _mm512_storeu_si512(self.block[j].as_mut_ptr().cast(), _mm512_permutex2var_epi64(lo, first_half, hi));
                _mm512_storeu_si512(self.block[j][8..].as_mut_ptr().cast(), _mm512_permutex2var_epi64(lo, second_half, hi));
            }
        }
        // The 64-bit block counters (words 12 and 13) move on, with the carry.
        let next_lo = _mm512_add_epi32(counter_lo, _mm512_set1_epi32(1));
        let carry = _mm512_cmpeq_epi32_mask(next_lo, _mm512_setzero_si512());
        let next_hi = _mm512_mask_add_epi32(counter_hi, carry, counter_hi, _mm512_set1_epi32(1));
        // SAFETY: 16-lane stores into 16-element arrays.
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

    fn streams(keys: impl Fn(usize) -> (u64, u64)) -> (ChaCha8Streams, Vec<ChaCha8Rng>) {
        let mut streams = ChaCha8Streams::new(SimdLevel::Avx512).expect("an AVX-512 CPU (build.rs found one)");
        let mut reference = Vec::new();
        for s in 0..STREAMS {
            let (k, stream) = keys(s);
            streams.set(s, key(k), stream);
            let mut rng = ChaCha8Rng::from_seed(key(k));
            rng.set_stream(stream);
            reference.push(rng);
        }
        (streams, reference)
    }

    /// Every stream, over many blocks: word for word `ChaCha8Rng`.
    #[test]
    #[cfg_attr(not(host_avx512), ignore = "this CPU has no AVX-512 (or FTSMC_SIMD caps it)")]
    fn streams_match_rand_chacha() {
        let (mut streams, mut reference) = streams(|s| (s as u64, if s % 3 == 0 { u64::MAX - s as u64 } else { s as u64 }));
        for round in 0..3000 {
            let (first, second) = streams.next_two_words();
            let (first, second) = (*first, *second);
            for s in 0..STREAMS {
                assert_eq!((first[s], second[s]), (reference[s].next_u64(), reference[s].next_u64()), "stream {s} round {round}");
            }
        }
    }

    /// The block counter carries from word 12 into word 13.
    #[test]
    #[cfg_attr(not(host_avx512), ignore = "this CPU has no AVX-512 (or FTSMC_SIMD caps it)")]
    fn block_counter_carries_into_the_high_word() {
        let (mut streams, _) = streams(|s| (s as u64 + 1, 5));
        streams.input[12] = [u32::MAX; STREAMS];
        let mut rng = ChaCha8Rng::from_seed(key(1));
        rng.set_stream(5);
        rng.set_word_pos(u128::from(u32::MAX) * 16);
        for _ in 0..3 * BLOCK_U64 / 2 {
            let (first, second) = streams.next_two_words();
            assert_eq!((first[0], second[0]), (rng.next_u64(), rng.next_u64()));
        }
    }
}
