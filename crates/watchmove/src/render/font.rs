//! A tiny bitmap font (5 columns, 7 rows above the baseline, 2 rows of descender) so that object
//! ids and captions can be drawn with tiny-skia, which has no text support.
//!
//! The glyph designs are our own. Each glyph is written as rows of `#` (ink) and `.` (paper),
//! top to bottom; rows after the last one given are blank.

/// Glyph width in font pixels.
pub const GLYPH_WIDTH: u32 = 5;
/// Rows above the baseline (the cap height).
pub const CAP_ROWS: u32 = 7;
/// Total rows of a glyph cell, descender included.
pub const CELL_ROWS: u32 = 9;
/// Horizontal distance from one glyph to the next, in font pixels (one blank column).
pub const ADVANCE: u32 = GLYPH_WIDTH + 1;

/// The glyph drawn for characters the font does not cover.
const FALLBACK: char = '?';

#[rustfmt::skip]
const GLYPHS: &[(char, &str)] = &[
    (' ', ""),
    ('0', ".###. #...# #..## #.#.# ##..# #...# .###."),
    ('1', "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###."),
    ('2', ".###. #...# ....# ...#. ..#.. .#... #####"),
    ('3', "##### ...#. ..#.. ...#. ....# #...# .###."),
    ('4', "...#. ..##. .#.#. #..#. ##### ...#. ...#."),
    ('5', "##### #.... ####. ....# ....# #...# .###."),
    ('6', "..##. .#... #.... ####. #...# #...# .###."),
    ('7', "##### ....# ...#. ..#.. .#... .#... .#..."),
    ('8', ".###. #...# #...# .###. #...# #...# .###."),
    ('9', ".###. #...# #...# .#### ....# ...#. .##.."),
    ('A', ".###. #...# #...# ##### #...# #...# #...#"),
    ('B', "####. #...# #...# ####. #...# #...# ####."),
    ('C', ".###. #...# #.... #.... #.... #...# .###."),
    ('D', "###.. #..#. #...# #...# #...# #..#. ###.."),
    ('E', "##### #.... #.... ####. #.... #.... #####"),
    ('F', "##### #.... #.... ####. #.... #.... #...."),
    ('G', ".###. #...# #.... #.### #...# #...# .####"),
    ('H', "#...# #...# #...# ##### #...# #...# #...#"),
    ('I', ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###."),
    ('J', "..### ...#. ...#. ...#. ...#. #..#. .##.."),
    ('K', "#...# #..#. #.#.. ##... #.#.. #..#. #...#"),
    ('L', "#.... #.... #.... #.... #.... #.... #####"),
    ('M', "#...# ##.## #.#.# #.#.# #...# #...# #...#"),
    ('N', "#...# #...# ##..# #.#.# #..## #...# #...#"),
    ('O', ".###. #...# #...# #...# #...# #...# .###."),
    ('P', "####. #...# #...# ####. #.... #.... #...."),
    ('Q', ".###. #...# #...# #...# #.#.# #..#. .##.#"),
    ('R', "####. #...# #...# ####. #.#.. #..#. #...#"),
    ('S', ".#### #.... #.... .###. ....# ....# ####."),
    ('T', "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#.."),
    ('U', "#...# #...# #...# #...# #...# #...# .###."),
    ('V', "#...# #...# #...# #...# #...# .#.#. ..#.."),
    ('W', "#...# #...# #...# #.#.# #.#.# #.#.# .#.#."),
    ('X', "#...# #...# .#.#. ..#.. .#.#. #...# #...#"),
    ('Y', "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#.."),
    ('Z', "##### ....# ...#. ..#.. .#... #.... #####"),
    ('a', "..... ..... .###. ....# .#### #...# .####"),
    ('b', "#.... #.... ####. #...# #...# #...# ####."),
    ('c', "..... ..... .###. #.... #.... #...# .###."),
    ('d', "....# ....# .#### #...# #...# #...# .####"),
    ('e', "..... ..... .###. #...# ##### #.... .###."),
    ('f', "..##. .#..# .#... ###.. .#... .#... .#..."),
    ('g', "..... ..... .#### #...# #...# #...# .#### ....# .###."),
    ('h', "#.... #.... #.##. ##..# #...# #...# #...#"),
    ('i', "..#.. ..... .##.. ..#.. ..#.. ..#.. .###."),
    ('j', "...#. ..... ..##. ...#. ...#. ...#. ...#. #..#. .##.."),
    ('k', "#.... #.... #..#. #.#.. ##... #.#.. #..#."),
    ('l', ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###."),
    ('m', "..... ..... ##.#. #.#.# #.#.# #.#.# #.#.#"),
    ('n', "..... ..... #.##. ##..# #...# #...# #...#"),
    ('o', "..... ..... .###. #...# #...# #...# .###."),
    ('p', "..... ..... ####. #...# #...# #...# ####. #.... #...."),
    ('q', "..... ..... .#### #...# #...# #...# .#### ....# ....#"),
    ('r', "..... ..... #.##. ##..# #.... #.... #...."),
    ('s', "..... ..... .#### #.... .###. ....# ####."),
    ('t', ".#... .#... ###.. .#... .#... .#..# ..##."),
    ('u', "..... ..... #...# #...# #...# #..## .##.#"),
    ('v', "..... ..... #...# #...# #...# .#.#. ..#.."),
    ('w', "..... ..... #...# #...# #.#.# #.#.# .#.#."),
    ('x', "..... ..... #...# .#.#. ..#.. .#.#. #...#"),
    ('y', "..... ..... #...# #...# #...# #...# .#### ....# .###."),
    ('z', "..... ..... ##### ...#. ..#.. .#... #####"),
    ('.', "..... ..... ..... ..... ..... .##.. .##.."),
    (',', "..... ..... ..... ..... ..... .##.. .##.. ..#.. .#..."),
    (':', "..... .##.. .##.. ..... .##.. .##.. ....."),
    (';', "..... .##.. .##.. ..... .##.. .##.. ..#.. .#..."),
    ('-', "..... ..... ..... ##### ..... ..... ....."),
    ('+', "..... ..#.. ..#.. ##### ..#.. ..#.. ....."),
    ('(', "...#. ..#.. .#... .#... .#... ..#.. ...#."),
    (')', ".#... ..#.. ...#. ...#. ...#. ..#.. .#..."),
    ('[', ".###. .#... .#... .#... .#... .#... .###."),
    (']', ".###. ...#. ...#. ...#. ...#. ...#. .###."),
    ('{', "...#. ..#.. ..#.. .#... ..#.. ..#.. ...#."),
    ('}', ".#... ..#.. ..#.. ...#. ..#.. ..#.. .#..."),
    ('=', "..... ..... ##### ..... ##### ..... ....."),
    ('/', "..... ....# ...#. ..#.. .#... #.... ....."),
    ('_', "..... ..... ..... ..... ..... ..... ..... #####"),
    ('?', ".###. #...# ....# ...#. ..#.. ..... ..#.."),
    ('!', "..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#.."),
    ('%', "##... ##..# ...#. ..#.. .#... #..## ...##"),
    ('>', ".#... ..#.. ...#. ....# ...#. ..#.. .#..."),
    ('<', "...#. ..#.. .#... #.... .#... ..#.. ...#."),
    ('\'', "..#.. ..#.. .#... ..... ..... ..... ....."),
    ('*', "..... ..#.. #.#.# .###. #.#.# ..#.. ....."),
    ('#', ".#.#. .#.#. ##### .#.#. ##### .#.#. .#.#."),
];

/// The ink of one glyph: bit `GLYPH_WIDTH - 1 - col` of `rows[row]` is set where the glyph has
/// ink (so the leftmost column is the highest bit).
pub type GlyphRows = [u8; CELL_ROWS as usize];

fn parse(pattern: &str) -> GlyphRows {
    let mut rows = [0u8; CELL_ROWS as usize];
    for (row, text) in rows.iter_mut().zip(pattern.split_whitespace()) {
        *row = text
            .bytes()
            .fold(0u8, |bits, cell| (bits << 1) | u8::from(cell == b'#'));
    }
    rows
}

/// Whether the font has a glyph of its own for `c` (otherwise `?` is drawn).
#[cfg(test)]
pub fn covers(c: char) -> bool {
    GLYPHS.iter().any(|(g, _)| *g == c)
}

/// The glyph for `c`, or the fallback glyph when the font does not cover it.
pub fn glyph(c: char) -> GlyphRows {
    let pattern = GLYPHS
        .iter()
        .find(|(g, _)| *g == c)
        .or_else(|| GLYPHS.iter().find(|(g, _)| *g == FALLBACK))
        .map_or("", |(_, p)| p);
    parse(pattern)
}

/// Width in font pixels of a line of `chars` characters (no trailing blank column).
pub fn line_width(chars: usize) -> u32 {
    match chars {
        0 => 0,
        n => (n as u32 - 1) * ADVANCE + GLYPH_WIDTH,
    }
}

/// The ink cells of `text` as `(column, row)` in font pixels, the first glyph's top-left at (0, 0).
pub fn ink_cells(text: &str) -> impl Iterator<Item = (u32, u32)> + '_ {
    text.chars().enumerate().flat_map(|(index, c)| {
        let rows = glyph(c);
        let left = index as u32 * ADVANCE;
        (0..CELL_ROWS).flat_map(move |row| {
            (0..GLYPH_WIDTH).filter_map(move |col| {
                let bit = GLYPH_WIDTH - 1 - col;
                ((rows[row as usize] >> bit) & 1 == 1).then_some((left + col, row))
            })
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_glyph_is_well_formed_and_unique() {
        for (i, (c, pattern)) in GLYPHS.iter().enumerate() {
            let rows: Vec<&str> = pattern.split_whitespace().collect();
            assert!(
                rows.len() <= CELL_ROWS as usize,
                "{c:?}: {} rows",
                rows.len()
            );
            assert!(
                *c == ' ' || rows.len() >= CAP_ROWS as usize,
                "{c:?}: too few rows"
            );
            for row in &rows {
                assert_eq!(row.len(), GLYPH_WIDTH as usize, "{c:?}: row {row:?}");
                assert!(
                    row.bytes().all(|b| b == b'#' || b == b'.'),
                    "{c:?}: {row:?}"
                );
            }
            assert!(
                *c == ' ' || glyph(*c).iter().any(|&r| r != 0),
                "{c:?} has no ink"
            );
            assert!(
                GLYPHS[..i].iter().all(|(g, _)| g != c),
                "{c:?} defined twice"
            );
        }
    }

    #[test]
    fn covers_the_promised_character_set() {
        let promised = ('a'..='z')
            .chain('A'..='Z')
            .chain('0'..='9')
            .chain(".,:-+()[]{}=/_ ".chars());
        for c in promised {
            assert!(covers(c), "{c:?} is not covered");
        }
        assert!(!covers('é'));
        assert_eq!(glyph('é'), glyph('?'));
    }

    #[test]
    fn glyphs_are_distinct_where_it_matters() {
        // Look-alike pairs a reader must be able to tell apart in ids and captions.
        for (a, b) in [
            ('0', 'O'),
            ('1', 'l'),
            ('1', 'I'),
            ('5', 'S'),
            ('8', 'B'),
            ('2', 'Z'),
        ] {
            assert_ne!(glyph(a), glyph(b), "{a:?} and {b:?} look the same");
        }
    }

    #[test]
    fn ink_cells_place_glyphs_side_by_side() {
        let one: Vec<_> = ink_cells("1").collect();
        let two: Vec<_> = ink_cells("11").collect();
        assert_eq!(two.len(), 2 * one.len());
        assert!(two.iter().all(|&(x, y)| x < line_width(2) && y < CELL_ROWS));
        assert!(two.contains(&(ADVANCE + 2, 0)), "second glyph's stem");
        assert_eq!(line_width(0), 0);
        assert_eq!(line_width(3), 17);
    }
}
