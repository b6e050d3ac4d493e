//! What the kernels' blocking takes from the CPU it runs on, read once: the sizes of its
//! data caches, and whether it runs 512-bit vector operations at full width.
//!
//! AMD's Zen 4 splits each 512-bit operation into two 256-bit halves (as do Zen 5's mobile
//! parts), so that AVX-512 there does the work of AVX2 per cycle; Zen 5's desktop and server
//! parts and Intel's AVX-512 Xeons (Sapphire Rapids and later) have full-width 512-bit FMA
//! units, twice the multiply-adds per cycle of AVX2. Where that changes what pays (see
//! [`Cpu::full_width_512`]), the kernels ask.
//!
//! The sizes come from CPUID (leaf 4 on Intel, 0x8000001D on AMD), which Linux's `lscpu`
//! reads too; where it tells nothing (another architecture), the defaults are those of the
//! machines the constants were first measured on (32 KiB of L1, 512 KiB of L2).

use std::sync::OnceLock;

/// The CPU's vendor, as far as the kernels care.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Vendor {
    Amd,
    Intel,
    Other,
}

/// The CPU the kernels run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Cpu {
    pub vendor: Vendor,
    /// The family and model, as CPUID's leaf 1 gives them (extended fields included).
    pub family: u32,
    pub model: u32,
    /// Whether it has AVX-512F.
    pub avx512: bool,
    /// Bytes of the L1 data cache and of the L2 cache of one core.
    pub l1d: usize,
    pub l2: usize,
}

/// The L1 data cache assumed where the CPU tells nothing.
const DEFAULT_L1D: usize = 32 << 10;

/// The L2 cache assumed where the CPU tells nothing.
const DEFAULT_L2: usize = 512 << 10;

impl Cpu {
    /// The CPU of this process (read on the first call).
    pub(crate) fn get() -> &'static Cpu {
        static CPU: OnceLock<Cpu> = OnceLock::new();
        CPU.get_or_init(Cpu::detect)
    }

    /// A CPU that tells nothing of itself: the defaults.
    pub(crate) const fn unknown() -> Cpu {
        Cpu {
            vendor: Vendor::Other,
            family: 0,
            model: 0,
            avx512: false,
            l1d: DEFAULT_L1D,
            l2: DEFAULT_L2,
        }
    }

    /// Reads the CPU through CPUID (the defaults elsewhere).
    fn detect() -> Cpu {
        #[cfg(target_arch = "x86_64")]
        {
            x86::detect()
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            Cpu::unknown()
        }
    }

    /// Whether its 512-bit vector operations run at full width: AVX-512 and not an AMD
    /// part that splits them (family 19h, Zen 3 and 4; Zen 5's mobile models of family
    /// 1Ah, 20h to 2Fh and 60h to 7Fh).
    pub(crate) fn full_width_512(&self) -> bool {
        let split = match (self.vendor, self.family) {
            (Vendor::Amd, 0x19) => true,
            (Vendor::Amd, 0x1a) => matches!(self.model, 0x20..=0x2f | 0x60..=0x7f),
            (Vendor::Amd, family) => family < 0x19,
            _ => false,
        };
        self.avx512 && !split
    }

    /// One line that names it for a report: vendor, family and model, caches, and the
    /// width of its 512-bit units.
    pub(crate) fn describe(&self) -> String {
        let vendor = match self.vendor {
            Vendor::Amd => "AMD",
            Vendor::Intel => "Intel",
            Vendor::Other => "unknown vendor",
        };
        let width = match (self.avx512, self.full_width_512()) {
            (false, _) => "no AVX-512",
            (true, true) => "full-width 512-bit FMA",
            (true, false) => "512-bit operations split in halves",
        };
        format!(
            "{vendor} family {:#x} model {:#x}, L1d {} KiB, L2 {} KiB, {width}",
            self.family,
            self.model,
            self.l1d >> 10,
            self.l2 >> 10
        )
    }
}

/// The bytes of a cache as a CPUID cache leaf (4 on Intel, 0x8000001D on AMD) describes it
/// in `ebx` and `ecx`: ways x partitions x line size x sets.
fn cache_bytes(ebx: u32, ecx: u32) -> usize {
    let ways = (ebx >> 22) as usize + 1;
    let partitions = ((ebx >> 12) & 0x3ff) as usize + 1;
    let line = (ebx & 0xfff) as usize + 1;
    let sets = ecx as usize + 1;
    ways * partitions * line * sets
}

/// The family and model of CPUID leaf 1's `eax`, extended fields included.
fn family_model(eax: u32) -> (u32, u32) {
    let base_family = (eax >> 8) & 0xf;
    let base_model = (eax >> 4) & 0xf;
    let family = if base_family == 0xf {
        base_family + ((eax >> 20) & 0xff)
    } else {
        base_family
    };
    let model = if base_family == 0x6 || base_family == 0xf {
        base_model | (((eax >> 16) & 0xf) << 4)
    } else {
        base_model
    };
    (family, model)
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{cache_bytes, family_model, Cpu, Vendor};
    use std::arch::x86_64::{__cpuid, __cpuid_count};

    /// The CPU, read through CPUID.
    #[allow(unused_unsafe)]
    pub(super) fn detect() -> Cpu {
        // SAFETY: CPUID exists on every x86-64 CPU (the intrinsics are safe functions since
        // Rust 1.87's standard library, unsafe before); leaves beyond the highest one that
        // leaf 0 (or 0x80000000) reports are not read.
        let leaf0 = unsafe { __cpuid(0) };
        let name: Vec<u8> = [leaf0.ebx, leaf0.edx, leaf0.ecx]
            .iter()
            .flat_map(|r| r.to_le_bytes())
            .collect();
        let vendor = match &name[..] {
            b"AuthenticAMD" => Vendor::Amd,
            b"GenuineIntel" => Vendor::Intel,
            _ => Vendor::Other,
        };
        let (family, model) = if leaf0.eax >= 1 {
            // SAFETY: leaf 1 exists (leaf 0 reports it).
            family_model(unsafe { __cpuid(1) }.eax)
        } else {
            (0, 0)
        };
        let mut cpu = Cpu {
            vendor,
            family,
            model,
            avx512: is_x86_feature_detected!("avx512f"),
            ..Cpu::unknown()
        };
        // The deterministic cache leaf: 4 on Intel, 0x8000001D on AMD (with topology
        // extensions, which every Zen has).
        let leaf = match vendor {
            Vendor::Intel if leaf0.eax >= 4 => Some(4),
            Vendor::Amd => {
                // SAFETY: leaf 0x80000000 exists on every x86-64 CPU.
                let highest = unsafe { __cpuid(0x8000_0000) }.eax;
                (highest >= 0x8000_001d).then_some(0x8000_001d)
            }
            _ => None,
        };
        let Some(leaf) = leaf else {
            return cpu;
        };
        for subleaf in 0..16 {
            // SAFETY: the leaf exists (checked above); its subleaves end with a null type.
            let r = unsafe { __cpuid_count(leaf, subleaf) };
            let (kind, level) = (r.eax & 0x1f, (r.eax >> 5) & 0x7);
            let bytes = cache_bytes(r.ebx, r.ecx);
            match (kind, level) {
                (0, _) => break,
                // Data or unified.
                (1 | 3, 1) => cpu.l1d = bytes,
                (1 | 3, 2) => cpu.l2 = bytes,
                _ => {}
            }
        }
        cpu
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cache_leaves_and_family_fields_decode() {
        // Zen 5's L1d (12 ways, 64-byte lines, 64 sets: 48 KiB) and L2 (16 ways, 1024 sets:
        // 1 MiB), as CPUID 0x8000001D gives them.
        assert_eq!(cache_bytes((11 << 22) | 63, 63), 48 << 10);
        assert_eq!(cache_bytes((15 << 22) | 63, 1023), 1 << 20);
        // Family 1Ah model 02h (an EPYC of Zen 5), family 6 model 8Fh (Sapphire Rapids).
        assert_eq!(family_model(0x00b0_0f21), (0x1a, 0x02));
        assert_eq!(family_model(0x0008_06f8), (0x6, 0x8f));
    }

    #[test]
    fn only_full_width_parts_count_as_full_width() {
        let cpu = |vendor, family, model, avx512| Cpu {
            vendor,
            family,
            model,
            avx512,
            ..Cpu::unknown()
        };
        assert!(cpu(Vendor::Amd, 0x1a, 0x02, true).full_width_512());
        assert!(cpu(Vendor::Amd, 0x1a, 0x44, true).full_width_512());
        assert!(!cpu(Vendor::Amd, 0x1a, 0x24, true).full_width_512());
        assert!(!cpu(Vendor::Amd, 0x19, 0x11, true).full_width_512());
        assert!(cpu(Vendor::Intel, 0x6, 0x8f, true).full_width_512());
        assert!(!cpu(Vendor::Intel, 0x6, 0x8f, false).full_width_512());
        assert!(!cpu(Vendor::Amd, 0x17, 0x31, false).full_width_512());
        let this = Cpu::get();
        assert!(
            this.l1d >= 4 << 10 && this.l2 >= this.l1d,
            "{}",
            this.describe()
        );
    }
}
