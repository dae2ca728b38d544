//! Combinatorics of a triangle mesh: its undirected edges, the one-ring of every vertex and
//! its connected pieces.

/// The undirected edges of `faces`, each once, as `[low, high]` vertex pairs, sorted. The
/// zero-length "edge" `[a, a]` of a face that repeats a vertex is left out.
///
/// # Shapes
/// - `faces`: `[m]`.
/// - returns `[e]`, `e ≤ 3m`.
pub fn edges(faces: &[[u32; 3]]) -> Vec<[u32; 2]> {
    let mut e: Vec<[u32; 2]> = faces
        .iter()
        .flat_map(|f| [[f[0], f[1]], [f[1], f[2]], [f[2], f[0]]])
        .filter(|[a, b]| a != b)
        .map(|[a, b]| if a < b { [a, b] } else { [b, a] })
        .collect();
    e.sort_unstable();
    e.dedup();
    e
}

/// One-ring neighbours of every vertex in compressed rows: the neighbours of `v` are
/// `neighbours[offsets[v]..offsets[v + 1]]`.
#[derive(Debug, Clone)]
pub struct Adjacency {
    /// `[n + 1]` row starts.
    pub offsets: Vec<usize>,
    /// Neighbour vertex indices, `[2 · e]`.
    pub neighbours: Vec<u32>,
}

impl Adjacency {
    /// Builds the adjacency of `n` vertices from an edge list.
    ///
    /// # Shapes
    /// - `edges`: `[e]` (see [`edges`]), indices `< n`, each edge once.
    pub fn from_edges(n: usize, edges: &[[u32; 2]]) -> Self {
        let mut offsets = vec![0usize; n + 1];
        for &[a, b] in edges {
            offsets[a as usize + 1] += 1;
            offsets[b as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut neighbours = vec![0u32; offsets[n]];
        for &[a, b] in edges {
            neighbours[fill[a as usize]] = b;
            fill[a as usize] += 1;
            neighbours[fill[b as usize]] = a;
            fill[b as usize] += 1;
        }
        Adjacency { offsets, neighbours }
    }

    /// The neighbours of `v`.
    pub fn of(&self, v: usize) -> &[u32] {
        &self.neighbours[self.offsets[v]..self.offsets[v + 1]]
    }
}

/// Connected pieces of a mesh (vertices joined by faces), by union–find.
///
/// # Shapes
/// - `n`: the vertex count; `faces`: `[m]`, indices `< n`.
/// - returns `(component [n], count)`: `component[v]` in `0..count`, numbered in order of
///   each piece's lowest vertex. A vertex used by no face is a piece of its own.
pub fn connected_components(n: usize, faces: &[[u32; 3]]) -> (Vec<u32>, usize) {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for f in faces {
        for (a, b) in [(f[0], f[1]), (f[1], f[2])] {
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
    }
    let mut label = vec![u32::MAX; n];
    let mut component = vec![0u32; n];
    let mut count = 0usize;
    for v in 0..n {
        let r = find(&mut parent, v as u32) as usize;
        if label[r] == u32::MAX {
            label[r] = count as u32;
            count += 1;
        }
        component[v] = label[r];
    }
    (component, count)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_are_unique_and_adjacency_symmetric() {
        let faces = [[0, 1, 2], [0, 2, 3]];
        let e = edges(&faces);
        assert_eq!(e, vec![[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]]);
        let adj = Adjacency::from_edges(4, &e);
        let mut n0 = adj.of(0).to_vec();
        n0.sort();
        assert_eq!(n0, vec![1, 2, 3]);
        assert_eq!(adj.of(1).len(), 2);
    }

    #[test]
    fn repeated_vertices_make_no_self_edge() {
        assert_eq!(edges(&[[0, 0, 1]]), vec![[0, 1]]);
    }

    #[test]
    fn pieces_and_lone_vertices() {
        // Two triangles sharing nothing, and vertex 6 on no face.
        let (c, count) = connected_components(7, &[[0, 1, 2], [3, 4, 5], [2, 0, 1]]);
        assert_eq!(count, 3);
        assert_eq!(c, vec![0, 0, 0, 1, 1, 1, 2]);
    }
}
