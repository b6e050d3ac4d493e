//! A grid of bits, one row of machine words per grid row.

use symrl_core::grid::{Grid, GridLike, GridShape, Pos};
use symrl_core::group::{GridSymmetry, D4};
use symrl_core::GroupAction;

/// A `rows x cols` grid of bits. Reads outside the grid give `false`.
///
/// Rows are stored as `u64` words (bit `x % 64` of word `x / 64`), so that a short run of
/// cells in one row (the camera footprint) is read and cleared with a few word operations.
/// Under a group element it turns as an image, through [`Grid`].
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct BitGrid {
    shape: GridShape,
    words_per_row: usize,
    words: Vec<u64>,
}

impl BitGrid {
    /// An all-`false` grid.
    pub fn new(shape: GridShape) -> Self {
        let words_per_row = shape.cols.div_ceil(64).max(1);
        BitGrid {
            shape,
            words_per_row,
            words: vec![0; words_per_row * shape.rows],
        }
    }

    /// The grid whose bit at `pos` is `f(pos)`.
    pub fn from_fn(shape: GridShape, mut f: impl FnMut(Pos) -> bool) -> Self {
        let mut grid = BitGrid::new(shape);
        for pos in shape.positions() {
            if f(pos) {
                grid.set(pos, true);
            }
        }
        grid
    }

    /// The bits of a boolean [`Grid`] (its first channel).
    pub fn from_grid(grid: &Grid<bool>) -> Self {
        BitGrid::from_fn(grid.shape(), |p| grid.get(p, 0).copied().unwrap_or(false))
    }

    /// The bits as a one-channel boolean [`Grid`].
    pub fn to_grid(&self) -> Grid<bool> {
        Grid::from_fn(self.shape, 1, |p, _| self.get(p))
    }

    /// Rows and columns.
    pub fn shape(&self) -> GridShape {
        self.shape
    }

    /// The bit at `pos`; `false` outside the grid.
    #[inline]
    pub fn get(&self, pos: Pos) -> bool {
        if !self.shape.contains(pos) {
            return false;
        }
        let (w, b) = self.locate(pos.x as usize, pos.y as usize);
        self.words[w] >> b & 1 == 1
    }

    /// Sets the bit at `pos`.
    ///
    /// # Panics
    /// When `pos` lies outside the grid.
    #[inline]
    pub fn set(&mut self, pos: Pos, value: bool) {
        assert!(
            self.shape.contains(pos),
            "{pos:?} is outside the {} grid",
            self.shape
        );
        let (w, b) = self.locate(pos.x as usize, pos.y as usize);
        if value {
            self.words[w] |= 1 << b;
        } else {
            self.words[w] &= !(1 << b);
        }
    }

    /// Clears every bit.
    pub fn clear(&mut self) {
        self.words.fill(0);
    }

    /// Copies the bits of `other`, which must have the same shape, reusing the buffer.
    ///
    /// # Panics
    /// When the shapes differ.
    pub fn copy_from(&mut self, other: &BitGrid) {
        assert_eq!(self.shape, other.shape, "bit grids of different shapes");
        self.words.copy_from_slice(&other.words);
    }

    /// Number of set bits.
    pub fn count_ones(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether any bit is set.
    pub fn any(&self) -> bool {
        self.words.iter().any(|&w| w != 0)
    }

    /// The set positions, row by row.
    pub fn ones(&self) -> impl Iterator<Item = Pos> + '_ {
        let wpr = self.words_per_row;
        self.words.iter().enumerate().flat_map(move |(i, &word)| {
            let (y, base) = ((i / wpr) as i32, ((i % wpr) * 64) as i32);
            BitIter(word).map(move |b| Pos::new(base + b as i32, y))
        })
    }

    /// The set positions, column by column (`x` ascending, then `y`).
    pub fn ones_x_major(&self) -> impl Iterator<Item = Pos> + '_ {
        let shape = self.shape;
        (0..shape.cols as i32)
            .flat_map(move |x| (0..shape.rows as i32).map(move |y| Pos::new(x, y)))
            .filter(|&p| self.get(p))
    }

    /// Clears the bits set in `other` (`self &= !other`).
    ///
    /// # Panics
    /// When the shapes differ.
    pub fn and_not_assign(&mut self, other: &BitGrid) {
        assert_eq!(self.shape, other.shape, "bit grids of different shapes");
        self.words
            .iter_mut()
            .zip(&other.words)
            .for_each(|(a, b)| *a &= !b);
    }

    /// The bits at `x0 .. x0 + len` of row `y` as the low `len` bits of a word (bit `i` is
    /// cell `x0 + i`); cells outside the grid read as `0`. `len` is at most 64.
    #[inline]
    pub fn row_bits(&self, y: i32, x0: i32, len: u32) -> u64 {
        debug_assert!(len <= 64);
        if y < 0 || y as usize >= self.shape.rows || len == 0 {
            return 0;
        }
        let row = &self.words[y as usize * self.words_per_row..][..self.words_per_row];
        let word_at = |i: i64| -> u64 {
            if i < 0 || i as usize >= row.len() {
                0
            } else {
                row[i as usize]
            }
        };
        let x0 = x0 as i64;
        let (w, b) = (x0.div_euclid(64), x0.rem_euclid(64) as u32);
        let pair = (word_at(w) as u128) | ((word_at(w + 1) as u128) << 64);
        let bits = (pair >> b) as u64;
        let mask = if len == 64 {
            u64::MAX
        } else {
            (1u64 << len) - 1
        };
        // Cells beyond the last column are zero in storage, so only the mask is needed.
        bits & mask
    }

    /// Clears the cells of row `y` given by the low bits of `bits`, placed at `x0` as in
    /// [`row_bits`](Self::row_bits). Bits that fall outside the grid are ignored.
    #[inline]
    pub fn clear_row_bits(&mut self, y: i32, x0: i32, bits: u64) {
        if y < 0 || y as usize >= self.shape.rows || bits == 0 {
            return;
        }
        let wpr = self.words_per_row;
        let row = &mut self.words[y as usize * wpr..][..wpr];
        let x0 = x0 as i64;
        let (w, b) = (x0.div_euclid(64), x0.rem_euclid(64) as u32);
        let pair = (bits as u128) << b;
        for (offset, part) in [(w, pair as u64), (w + 1, (pair >> 64) as u64)] {
            if part != 0 && offset >= 0 && (offset as usize) < wpr {
                row[offset as usize] &= !part;
            }
        }
    }

    #[inline]
    fn locate(&self, x: usize, y: usize) -> (usize, u32) {
        (y * self.words_per_row + x / 64, (x % 64) as u32)
    }
}

impl std::fmt::Debug for BitGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "BitGrid {} [", self.shape)?;
        for y in 0..self.shape.rows as i32 {
            let row: String = (0..self.shape.cols as i32)
                .map(|x| if self.get(Pos::new(x, y)) { '1' } else { '0' })
                .collect();
            writeln!(f, "  {row}")?;
        }
        write!(f, "]")
    }
}

impl GridLike for BitGrid {
    fn shape(&self) -> GridShape {
        self.shape
    }

    fn act_grid(&self, g: D4) -> Self {
        BitGrid::from_grid(&self.to_grid().act_grid(g))
    }
}

impl<G: GridSymmetry> GroupAction<G> for BitGrid {
    fn act(&self, g: G) -> Self {
        self.act_grid(g.to_d4())
    }
}

/// The indices of the set bits of a word, lowest first.
pub(crate) struct BitIter(pub u64);

impl Iterator for BitIter {
    type Item = u32;

    #[inline]
    fn next(&mut self) -> Option<u32> {
        if self.0 == 0 {
            return None;
        }
        let b = self.0.trailing_zeros();
        self.0 &= self.0 - 1;
        Some(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_bits_read_and_clear_across_words() {
        let shape = GridShape::new(3, 130);
        let mut g = BitGrid::from_fn(shape, |p| p.y == 1 && p.x % 3 == 0);
        let bits = g.row_bits(1, 62, 5); // cells 62..67: 63 and 66 set
        assert_eq!(bits, 0b10010);
        g.clear_row_bits(1, 62, bits);
        assert!(!g.get(Pos::new(63, 1)) && !g.get(Pos::new(66, 1)));
        assert!(g.get(Pos::new(60, 1)) && g.get(Pos::new(69, 1)));
        // Windows hanging over the left or right edge read zeros there.
        assert_eq!(g.row_bits(1, -2, 5), 0b00100);
        assert_eq!(g.row_bits(1, 127, 5), 0b00100); // cell 129
        assert_eq!(g.row_bits(5, 0, 5), 0);
    }

    #[test]
    fn counts_and_orders() {
        let g = BitGrid::from_fn(GridShape::new(2, 3), |p| p.x != 1);
        assert_eq!(g.count_ones(), 4);
        let xy = |ps: Vec<Pos>| ps.into_iter().map(|p| (p.x, p.y)).collect::<Vec<_>>();
        assert_eq!(xy(g.ones().collect()), [(0, 0), (2, 0), (0, 1), (2, 1)]);
        assert_eq!(
            xy(g.ones_x_major().collect()),
            [(0, 0), (0, 1), (2, 0), (2, 1)]
        );
    }
}
