//! A strict little reader of VTK XML PolyData with appended raw data, written
//! independently of crease's writer so the tests check the file, not the code:
//! the XML part is parsed as XML (balanced tags, quoted attributes, declaration
//! and comments), the appended blocks are decoded from their `offset`
//! attributes and the `header_type`, and the bytes after the last block must be
//! exactly the closing tags. Panics (a test failure) on anything malformed.

use std::collections::HashMap;

/// One XML element.
#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub attrs: HashMap<String, String>,
    pub children: Vec<Element>,
}

impl Element {
    /// The attribute `k`, which must exist.
    pub fn attr(&self, k: &str) -> &str {
        self.attrs
            .get(k)
            .unwrap_or_else(|| panic!("<{}> lacks attribute {k}", self.name))
    }

    /// The only child called `name`.
    pub fn child(&self, name: &str) -> &Element {
        let found: Vec<&Element> = self.children.iter().filter(|c| c.name == name).collect();
        assert_eq!(found.len(), 1, "<{}> must have one <{name}>", self.name);
        found[0]
    }

    /// The `DataArray` child whose `Name` is `name`.
    pub fn array(&self, name: &str) -> &Element {
        self.children
            .iter()
            .find(|c| {
                c.name == "DataArray" && c.attrs.get("Name").map(String::as_str) == Some(name)
            })
            .unwrap_or_else(|| panic!("<{}> has no DataArray {name}", self.name))
    }
}

struct Parser<'a> {
    s: &'a [u8],
    at: usize,
}

impl Parser<'_> {
    fn rest(&self) -> &[u8] {
        &self.s[self.at..]
    }

    fn skip_ws(&mut self) {
        while self.at < self.s.len() && self.s[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
    }

    fn skip_past(&mut self, end: &str) {
        let pos = find(self.rest(), end.as_bytes()).unwrap_or_else(|| panic!("no {end}"));
        self.at += pos + end.len();
    }

    /// Skips whitespace, the XML declaration and comments.
    fn skip_misc(&mut self) {
        loop {
            self.skip_ws();
            if self.rest().starts_with(b"<?") {
                self.skip_past("?>");
            } else if self.rest().starts_with(b"<!--") {
                let body_end = find(self.rest(), b"-->").expect("unterminated comment");
                assert!(
                    !self.rest()[4..body_end].windows(2).any(|w| w == b"--"),
                    "'--' inside a comment"
                );
                self.skip_past("-->");
            } else {
                return;
            }
        }
    }

    fn name(&mut self) -> String {
        let start = self.at;
        while self.at < self.s.len()
            && (self.s[self.at].is_ascii_alphanumeric() || b"_:-.".contains(&self.s[self.at]))
        {
            self.at += 1;
        }
        assert!(self.at > start, "expected a name at byte {start}");
        String::from_utf8(self.s[start..self.at].to_vec()).unwrap()
    }

    fn element(&mut self) -> Element {
        self.skip_misc();
        assert_eq!(self.s[self.at], b'<', "expected '<' at byte {}", self.at);
        self.at += 1;
        let name = self.name();
        let mut attrs = HashMap::new();
        loop {
            self.skip_ws();
            match self.s[self.at] {
                b'/' => {
                    assert_eq!(self.s[self.at + 1], b'>');
                    self.at += 2;
                    return Element {
                        name,
                        attrs,
                        children: Vec::new(),
                    };
                }
                b'>' => {
                    self.at += 1;
                    break;
                }
                _ => {
                    let k = self.name();
                    self.skip_ws();
                    assert_eq!(self.s[self.at], b'=', "attribute {k} without '='");
                    self.at += 1;
                    self.skip_ws();
                    let q = self.s[self.at];
                    assert!(q == b'"' || q == b'\'', "unquoted attribute {k}");
                    self.at += 1;
                    let end = self.rest().iter().position(|&c| c == q).unwrap();
                    let v = String::from_utf8(self.rest()[..end].to_vec()).unwrap();
                    assert!(!v.contains('<'), "'<' in attribute {k}");
                    self.at += end + 1;
                    assert!(attrs.insert(k.clone(), v).is_none(), "duplicate {k}");
                }
            }
        }
        let mut children = Vec::new();
        loop {
            self.skip_misc();
            if self.rest().starts_with(b"</") {
                self.at += 2;
                let close = self.name();
                assert_eq!(close, name, "</{close}> closes <{name}>");
                self.skip_ws();
                assert_eq!(self.s[self.at], b'>');
                self.at += 1;
                return Element {
                    name,
                    attrs,
                    children,
                };
            }
            assert!(
                self.s[self.at] == b'<',
                "text content inside <{name}> at byte {}",
                self.at
            );
            children.push(self.element());
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// A parsed `.vtp` file: the `<Piece>`, its cells' tag and the appended bytes.
pub struct Vtp {
    pub root: Element,
    appended: Vec<u8>,
    wide_headers: bool,
}

/// The decoded content of a PolyData piece.
pub struct PolyData {
    pub points: Vec<[f32; 3]>,
    /// Cells (polygons or lines), each its point ids.
    pub cells: Vec<Vec<i64>>,
    pub point_data: HashMap<String, Vec<f64>>,
    /// `NumberOfPolys` / `NumberOfLines` as the piece announces it.
    pub announced_cells: usize,
}

impl Vtp {
    /// Parses `bytes` (the whole file).
    pub fn parse(bytes: &[u8]) -> Vtp {
        let tag = find(bytes, b"<AppendedData").expect("no <AppendedData>");
        let open_end = tag + bytes[tag..].iter().position(|&c| c == b'>').unwrap();
        let underscore = open_end
            + 1
            + bytes[open_end + 1..]
                .iter()
                .position(|&c| c == b'_')
                .unwrap();
        assert!(
            bytes[open_end + 1..underscore]
                .iter()
                .all(u8::is_ascii_whitespace),
            "only whitespace before '_'"
        );
        let mut xml = bytes[..open_end + 1].to_vec();
        xml.extend_from_slice(b"</AppendedData></VTKFile>");
        let mut p = Parser { s: &xml, at: 0 };
        let root = p.element();
        p.skip_misc();
        assert_eq!(p.at, xml.len(), "trailing XML");
        assert_eq!(root.name, "VTKFile");
        assert_eq!(root.attr("type"), "PolyData");
        assert_eq!(root.attr("byte_order"), "LittleEndian");
        let wide_headers = match root.attrs.get("header_type").map(String::as_str) {
            Some("UInt64") => true,
            Some("UInt32") | None => false,
            Some(other) => panic!("header_type {other}"),
        };
        assert_eq!(root.child("AppendedData").attr("encoding"), "raw");
        let vtp = Vtp {
            root,
            appended: bytes[underscore + 1..].to_vec(),
            wide_headers,
        };
        vtp.check_tail();
        vtp
    }

    /// The `<Piece>` of `<PolyData>`.
    pub fn piece(&self) -> &Element {
        self.root.child("PolyData").child("Piece")
    }

    /// Every appended DataArray of the piece.
    fn arrays(&self) -> Vec<&Element> {
        let piece = self.piece();
        piece
            .children
            .iter()
            .flat_map(|s| s.children.iter())
            .filter(|a| a.name == "DataArray")
            .collect()
    }

    /// The bytes after the last block must be the closing tags only.
    fn check_tail(&self) {
        let end = self
            .arrays()
            .iter()
            .map(|a| {
                let off: usize = a.attr("offset").parse().unwrap();
                off + self.header_len() + self.block(a).len()
            })
            .max()
            .unwrap_or(0);
        let tail = std::str::from_utf8(&self.appended[end..]).expect("text after the data");
        let words: Vec<&str> = tail.split_whitespace().collect();
        assert_eq!(words, ["</AppendedData>", "</VTKFile>"], "tail {tail:?}");
    }

    fn header_len(&self) -> usize {
        if self.wide_headers {
            8
        } else {
            4
        }
    }

    /// The raw bytes of an appended array's block.
    pub fn block(&self, a: &Element) -> &[u8] {
        assert_eq!(a.attr("format"), "appended");
        let off: usize = a.attr("offset").parse().unwrap();
        let h = &self.appended[off..off + self.header_len()];
        let n = if self.wide_headers {
            u64::from_le_bytes(h.try_into().unwrap()) as usize
        } else {
            u32::from_le_bytes(h.try_into().unwrap()) as usize
        };
        let start = off + self.header_len();
        &self.appended[start..start + n]
    }

    /// The array's values as f64, decoded by its `type`.
    pub fn values(&self, a: &Element) -> Vec<f64> {
        let b = self.block(a);
        let (size, f): (usize, fn(&[u8]) -> f64) = match a.attr("type") {
            "Float32" => (4, |c| f32::from_le_bytes(c.try_into().unwrap()) as f64),
            "UInt8" => (1, |c| c[0] as f64),
            "Int32" => (4, |c| i32::from_le_bytes(c.try_into().unwrap()) as f64),
            "Int64" => (8, |c| i64::from_le_bytes(c.try_into().unwrap()) as f64),
            "UInt32" => (4, |c| u32::from_le_bytes(c.try_into().unwrap()) as f64),
            t => panic!("unexpected type {t}"),
        };
        assert_eq!(b.len() % size, 0, "block length");
        b.chunks_exact(size).map(f).collect()
    }

    /// Decodes the piece: points, the cells under `cells` (`Polys` or
    /// `Lines`) from connectivity + offsets, and every point-data array.
    pub fn polydata(&self, cells: &str) -> PolyData {
        let piece = self.piece();
        let n: usize = piece.attr("NumberOfPoints").parse().unwrap();
        let coords = self.values(piece.child("Points").array("Points"));
        let pts_el = piece.child("Points").array("Points");
        assert_eq!(pts_el.attr("NumberOfComponents"), "3");
        assert_eq!(coords.len(), 3 * n, "point count");
        let points = coords
            .chunks_exact(3)
            .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
            .collect();
        let c = piece.child(cells);
        let conn = self.values(c.array("connectivity"));
        let offsets = self.values(c.array("offsets"));
        let mut out = Vec::with_capacity(offsets.len());
        let mut start = 0usize;
        for &o in &offsets {
            let o = o as usize;
            assert!(
                o >= start && o <= conn.len(),
                "offsets increase within connectivity"
            );
            out.push(conn[start..o].iter().map(|&v| v as i64).collect());
            start = o;
        }
        assert_eq!(start, conn.len(), "the last offset ends the connectivity");
        let announced = match cells {
            "Polys" => "NumberOfPolys",
            _ => "NumberOfLines",
        };
        let mut point_data = HashMap::new();
        for a in &piece.child("PointData").children {
            let v = self.values(a);
            assert_eq!(v.len(), n, "point data {} per point", a.attr("Name"));
            point_data.insert(a.attr("Name").to_string(), v);
        }
        PolyData {
            points,
            cells: out,
            point_data,
            announced_cells: piece.attr(announced).parse().unwrap(),
        }
    }
}
