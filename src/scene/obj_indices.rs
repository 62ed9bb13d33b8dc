//! Face indices that point past an OBJ file's texture-coordinate or normal
//! lists, found with the line they are on (tobj drops such indices without a
//! word when the file has no list of that kind, and refuses without a line
//! when it has one).
//!
//! A face vertex is `v`, `v/vt`, `v//vn` or `v/vt/vn`; indices count from 1,
//! negative ones back from the last element defined so far. A positive index
//! may name an element defined later in the file, so it is checked against
//! the file's whole list.

/// The first face vertex of one kind whose index is past its list.
#[derive(Clone, Debug, PartialEq)]
pub struct PastTheList {
    /// 1-based line of the face.
    pub line: usize,
    /// "texture coordinate" or "normal".
    pub what: &'static str,
    pub index: i64,
    /// Elements of that kind in the file (positive index) or defined before
    /// the line (negative index).
    pub count: usize,
    /// Faces with such an index, in all.
    pub faces: usize,
}

impl std::fmt::Display for PastTheList {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let others = match self.faces {
            1 => String::new(),
            n => format!(" ({n} faces in all)"),
        };
        write!(
            f,
            "line {}: {} index {} points past the file's {} {}s{others}",
            self.line, self.what, self.index, self.count, self.what
        )
    }
}

/// Texture-coordinate and normal indices past their lists (at most one
/// report of each kind: its first line and the count of faces).
pub fn past_the_lists(text: &str) -> Vec<PastTheList> {
    let total = |tag: &str| {
        text.lines()
            .filter(|l| l.split_whitespace().next() == Some(tag))
            .count()
    };
    let (all_vt, all_vn) = (total("vt"), total("vn"));
    let (mut seen_vt, mut seen_vn) = (0usize, 0usize);
    let mut found: [Option<PastTheList>; 2] = [None, None];
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vt") => seen_vt += 1,
            Some("vn") => seen_vn += 1,
            Some("f") => {
                let mut bad = [None, None];
                for vertex in words {
                    let mut parts = vertex.split('/');
                    let _v = parts.next();
                    for (k, (part, all, seen)) in [
                        (parts.next(), all_vt, seen_vt),
                        (parts.next(), all_vn, seen_vn),
                    ]
                    .into_iter()
                    .enumerate()
                    {
                        let Some(Ok(index)) = part.filter(|p| !p.is_empty()).map(str::parse::<i64>)
                        else {
                            continue;
                        };
                        let count = if index < 0 { seen } else { all };
                        if index == 0 || index.unsigned_abs() > count as u64 {
                            bad[k].get_or_insert((index, count));
                        }
                    }
                }
                for (k, b) in bad.into_iter().enumerate() {
                    if let Some((index, count)) = b {
                        match &mut found[k] {
                            Some(p) => p.faces += 1,
                            None => {
                                found[k] = Some(PastTheList {
                                    line: i + 1,
                                    what: ["texture coordinate", "normal"][k],
                                    index,
                                    count,
                                    faces: 1,
                                })
                            }
                        }
                    }
                }
            }
            _ => {}
        }
    }
    found.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_first_line_of_each_kind() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1/2 2/1 3/1\nf 1//4 2//4 3//4\nf 1/5 2/1 3/1\n";
        let p = past_the_lists(text);
        assert_eq!(
            p,
            vec![
                PastTheList {
                    line: 6,
                    what: "texture coordinate",
                    index: 2,
                    count: 1,
                    faces: 2
                },
                PastTheList {
                    line: 7,
                    what: "normal",
                    index: 4,
                    count: 0,
                    faces: 1
                },
            ]
        );
        assert_eq!(
            p[0].to_string(),
            "line 6: texture coordinate index 2 points past the file's 1 texture coordinates (2 faces in all)"
        );
    }

    #[test]
    fn negative_indices_count_back_from_what_is_defined() {
        // vt -1 on line 3 names the only one defined so far; -2 is past it,
        // though a second vt follows.
        let text = "v 0 0 0\nvt 0 0\nf 1/-1 1/-1 1/-1\nf 1/-2 1/-1 1/-1\nvt 1 1\nf 1/2 1/1 1/1\n";
        let p = past_the_lists(text);
        assert_eq!(p.len(), 1);
        assert_eq!((p[0].line, p[0].index, p[0].count), (4, -2, 1));
    }
}
