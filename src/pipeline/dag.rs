//! The stage graph (petgraph): an edge from each dependency to its dependant.
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::BTreeMap;

pub struct Graph {
    pub g: DiGraph<String, ()>,
    pub idx: BTreeMap<String, NodeIndex>,
    order: Vec<String>,
}

impl Graph {
    /// Build from (stage, dependencies) pairs.
    pub fn from_deps(stages: &[(String, Vec<String>)]) -> Graph {
        let mut g = DiGraph::new();
        let mut idx = BTreeMap::new();
        for (n, _) in stages {
            idx.insert(n.clone(), g.add_node(n.clone()));
        }
        for (n, deps) in stages {
            for d in deps {
                if let (Some(&a), Some(&b)) = (idx.get(d), idx.get(n)) {
                    g.add_edge(a, b, ());
                }
            }
        }
        Graph {
            g,
            idx,
            order: stages.iter().map(|(n, _)| n.clone()).collect(),
        }
    }

    /// A cycle, as the stages on it in dependency order, if there is one.
    pub fn find_cycle(&self) -> Option<Vec<String>> {
        let sccs = petgraph::algo::tarjan_scc(&self.g);
        // Report the cycle that starts with the earliest stage in the file.
        let mut cycles: Vec<Vec<String>> = sccs
            .into_iter()
            .filter(|c| c.len() > 1 || self.g.contains_edge(c[0], c[0]))
            .map(|c| {
                let names: Vec<String> = c.iter().map(|&i| self.g[i].clone()).collect();
                self.order_cycle(&names)
            })
            .collect();
        cycles.sort_by_key(|c| {
            self.order
                .iter()
                .position(|n| *n == c[0])
                .unwrap_or(usize::MAX)
        });
        cycles.into_iter().next()
    }

    /// Walk the cycle from its earliest stage along the edges.
    fn order_cycle(&self, members: &[String]) -> Vec<String> {
        let start = self
            .order
            .iter()
            .find(|n| members.contains(n))
            .cloned()
            .unwrap_or_else(|| members[0].clone());
        let mut out = vec![start.clone()];
        let mut cur = start;
        while out.len() < members.len() {
            let next = self
                .g
                .neighbors(self.idx[&cur])
                .map(|i| self.g[i].clone())
                .filter(|n| members.contains(n) && !out.contains(n))
                .min_by_key(|n| self.order.iter().position(|o| o == n));
            match next {
                Some(n) => {
                    out.push(n.clone());
                    cur = n;
                }
                None => break,
            }
        }
        out
    }

    /// Stages in an order where every dependency comes first; ties keep file order (the
    /// first stage in the file whose dependencies are all placed comes next). Stages on a
    /// cycle are left out: callers check `find_cycle` first.
    pub fn topo_order(&self) -> Vec<String> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let pos: BTreeMap<&str, usize> = self
            .order
            .iter()
            .enumerate()
            .map(|(i, n)| (n.as_str(), i))
            .collect();
        let mut waiting: Vec<usize> = self
            .order
            .iter()
            .map(|n| {
                self.g
                    .neighbors_directed(self.idx[n], petgraph::Direction::Incoming)
                    .count()
            })
            .collect();
        let mut ready: BinaryHeap<Reverse<usize>> = (0..self.order.len())
            .filter(|&i| waiting[i] == 0)
            .map(Reverse)
            .collect();
        let mut done = Vec::with_capacity(self.order.len());
        while let Some(Reverse(i)) = ready.pop() {
            let n = &self.order[i];
            done.push(n.clone());
            for c in self.g.neighbors(self.idx[n]) {
                let ci = pos[self.g[c].as_str()];
                waiting[ci] -= 1;
                if waiting[ci] == 0 {
                    ready.push(Reverse(ci));
                }
            }
        }
        done
    }

    /// Direct dependencies of a stage.
    pub fn deps(&self, name: &str) -> Vec<String> {
        self.g
            .neighbors_directed(self.idx[name], petgraph::Direction::Incoming)
            .map(|i| self.g[i].clone())
            .collect()
    }

    /// Everything downstream of `name` (not including it).
    pub fn descendants(&self, name: &str) -> Vec<String> {
        let mut out = Vec::new();
        let mut dfs = petgraph::visit::Dfs::new(&self.g, self.idx[name]);
        while let Some(n) = dfs.next(&self.g) {
            if self.g[n] != name {
                out.push(self.g[n].clone());
            }
        }
        out
    }
}
