//! [`set_bits`]: the indices of the set bits of a bit set held as 64-bit words (bit `i % 64` of
//! word `i / 64` is index `i`), what the per-cell bit sets of the crate are read back as.

/// The indices of the bits set in `words`, ascending.
pub fn set_bits(words: &[u64]) -> impl Iterator<Item = u32> + '_ {
    words.iter().enumerate().flat_map(|(word, &bits)| {
        let mut bits = bits;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let bit = bits.trailing_zeros();
                bits &= bits - 1;
                (word as u32) * 64 + bit
            })
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_the_set_bits_in_order_across_words() {
        let words = [0b1001, 0, 1 << 63 | 1];
        assert_eq!(set_bits(&words).collect::<Vec<_>>(), vec![0, 3, 128, 191]);
        assert_eq!(set_bits(&[]).count(), 0);
    }
}
