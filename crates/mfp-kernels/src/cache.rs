//! Cache sizes detected at run time, and the row blocking derived from them.
//!
//! A product walks each weight panel (in L1) against the rows of `x`; when `x` is larger than
//! what L2 keeps next to the weights (the encoder's whole-history products: 16 steps × N rows),
//! each panel would re-stream `x` from L3. Rows are therefore taken in blocks whose `x` slice
//! fills about half of this core's L2. Blocking rows changes no result bit (see the `tile` module).

use std::sync::OnceLock;

/// Data cache sizes of this core, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CacheSizes {
    pub l1d: usize,
    pub l2: usize,
}

impl Default for CacheSizes {
    /// What to assume when nothing can be read: 32 KB L1d, 1 MB L2.
    fn default() -> Self {
        CacheSizes {
            l1d: 32 << 10,
            l2: 1 << 20,
        }
    }
}

/// This core's cache sizes (Linux sysfs `cpu0/cache`; [`CacheSizes::default`] elsewhere or if
/// unreadable). `MFP_L2_BYTES` overrides the L2 size (for experiments).
pub fn cache_sizes() -> CacheSizes {
    static SIZES: OnceLock<CacheSizes> = OnceLock::new();
    *SIZES.get_or_init(|| {
        let mut c = read_sysfs().unwrap_or_default();
        if let Some(l2) = std::env::var("MFP_L2_BYTES")
            .ok()
            .and_then(|v| v.parse().ok())
        {
            c.l2 = l2;
        }
        c
    })
}

fn read_sysfs() -> Option<CacheSizes> {
    let mut out = CacheSizes::default();
    let mut found = false;
    for i in 0..8 {
        let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{i}");
        let read = |f: &str| std::fs::read_to_string(format!("{dir}/{f}")).ok();
        let (Some(level), Some(kind), Some(size)) = (read("level"), read("type"), read("size"))
        else {
            continue;
        };
        let Some(bytes) = parse_size(size.trim()) else {
            continue;
        };
        match (level.trim(), kind.trim()) {
            ("1", "Data") => out.l1d = bytes,
            ("2", "Unified" | "Data") => {
                out.l2 = bytes;
                found = true;
            }
            _ => {}
        }
    }
    found.then_some(out)
}

/// `"48K"`, `"2048K"`, `"1M"` or plain bytes.
fn parse_size(s: &str) -> Option<usize> {
    let (num, mul) = match s.chars().last()? {
        'K' | 'k' => (&s[..s.len() - 1], 1 << 10),
        'M' | 'm' => (&s[..s.len() - 1], 1 << 20),
        _ => (s, 1),
    };
    num.parse::<usize>().ok()?.checked_mul(mul)
}

/// Rows per cache block for an inner dimension `k`: half of L2 for the block's `x` rows, at
/// least 64 rows, a multiple of 8 (so every register tile shape divides it).
pub fn block_rows(k: usize) -> usize {
    let l2 = cache_sizes().l2;
    let rows = (l2 / 2) / (4 * k.max(1));
    (rows.max(64) / 8) * 8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_blocks_are_multiples_of_eight() {
        assert_eq!(parse_size("48K"), Some(48 << 10));
        assert_eq!(parse_size("2048K"), Some(2 << 20));
        assert_eq!(parse_size("1M"), Some(1 << 20));
        assert_eq!(parse_size("512"), Some(512));
        assert_eq!(parse_size("x"), None);
        let c = cache_sizes();
        assert!(c.l1d >= 4096 && c.l2 >= 65536, "{c:?}");
        for k in [0, 1, 10, 64, 256, 1024, 1 << 20] {
            let b = block_rows(k);
            assert!(b >= 64 && b.is_multiple_of(8), "k = {k}: {b}");
        }
    }
}
