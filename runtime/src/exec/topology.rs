//! Up-front validation of a run's topology (ids and neighbour lists), and routing of each
//! outbox against it.
//!
//! The executor works on dense indices (an actor's position in the id-sorted list), so the
//! topology also precomputes, for every actor and every neighbour, where that neighbour keeps
//! the actor in its own (ascending) list: delivering a message is then two array look-ups.

use crate::actor::{Actor, ActorId, Outbox};

/// The validated neighbour graph of a run, indexed by dense actor index.
#[derive(Debug)]
pub(crate) struct Topology {
    /// Actor ids, ascending; position = dense index.
    ids: Vec<ActorId>,
    /// Neighbour ids of each actor, ascending.
    neighbours: Vec<Vec<ActorId>>,
    /// For each actor and neighbour position `k`: the neighbour's dense index and the
    /// position of this actor in the neighbour's list.
    links: Vec<Vec<(usize, usize)>>,
}

impl Topology {
    /// Validates the actors' ids and neighbour lists. `actors` must be sorted by id.
    ///
    /// Checks: ids unique; each list strictly ascending, without the actor itself, naming
    /// only actors of the run; and symmetric (`a` lists `b` iff `b` lists `a`).
    pub(crate) fn new<A: Actor>(actors: &[A]) -> Result<Self, String> {
        let ids: Vec<ActorId> = actors.iter().map(Actor::id).collect();
        if let Some(w) = ids.windows(2).find(|w| w[0] >= w[1]) {
            // Sorted input, so a non-increasing pair is a duplicate.
            return Err(format!("duplicate actor id {}", w[1]));
        }
        let neighbours: Vec<Vec<ActorId>> =
            actors.iter().map(|a| a.neighbours().to_vec()).collect();
        for (&id, list) in ids.iter().zip(&neighbours) {
            if list.windows(2).any(|w| w[0] >= w[1]) {
                return Err(format!(
                    "actor {id}: neighbour list {list:?} is not strictly ascending"
                ));
            }
            if list.binary_search(&id).is_ok() {
                return Err(format!("actor {id} lists itself as a neighbour"));
            }
            if let Some(&missing) = list.iter().find(|n| ids.binary_search(n).is_err()) {
                return Err(format!(
                    "actor {id} lists neighbour {missing}, which is not an actor of this run"
                ));
            }
        }
        let mut links = Vec::with_capacity(ids.len());
        for (&id, list) in ids.iter().zip(&neighbours) {
            let mut row = Vec::with_capacity(list.len());
            for nb in list {
                // Checked above: every neighbour is an actor of the run.
                let Ok(j) = ids.binary_search(nb) else {
                    return Err(format!("actor {id} lists unknown neighbour {nb}"));
                };
                let Ok(back) = neighbours[j].binary_search(&id) else {
                    return Err(format!(
                        "asymmetric neighbours: actor {id} lists {nb} but actor {nb} does not list {id}"
                    ));
                };
                row.push((j, back));
            }
            links.push(row);
        }
        Ok(Self {
            ids,
            neighbours,
            links,
        })
    }

    /// Number of actors.
    pub(crate) fn len(&self) -> usize {
        self.ids.len()
    }

    /// Id of the actor at dense index `i`.
    pub(crate) fn id(&self, i: usize) -> ActorId {
        self.ids[i]
    }

    /// Neighbour ids of actor `i`, ascending.
    pub(crate) fn neighbours(&self, i: usize) -> &[ActorId] {
        &self.neighbours[i]
    }

    /// For each neighbour position of actor `i`: the neighbour's dense index and the position
    /// of `i` in that neighbour's list.
    pub(crate) fn links(&self, i: usize) -> &[(usize, usize)] {
        &self.links[i]
    }

    /// Checks that `outbox` (from actor `i`) holds exactly one message for each neighbour and
    /// returns the messages in neighbour order.
    pub(crate) fn route<M>(&self, i: usize, outbox: Outbox<M>) -> Result<Vec<M>, String> {
        let list = &self.neighbours[i];
        let mut slots: Vec<Option<M>> = std::iter::repeat_with(|| None).take(list.len()).collect();
        for (dest, msg) in outbox {
            let Ok(k) = list.binary_search(&dest) else {
                return Err(format!(
                    "message to {dest}, which is not a neighbour (neighbours: {list:?})"
                ));
            };
            if slots[k].replace(msg).is_some() {
                return Err(format!("more than one message to neighbour {dest}"));
            }
        }
        let missing: Vec<ActorId> = list
            .iter()
            .zip(&slots)
            .filter(|(_, m)| m.is_none())
            .map(|(&id, _)| id)
            .collect();
        if !missing.is_empty() {
            return Err(format!("no message to neighbour(s) {missing:?}"));
        }
        Ok(slots.into_iter().flatten().collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::{Inbox, StepOutput};
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct Node(ActorId, Vec<ActorId>);

    #[derive(Debug, thiserror::Error)]
    #[error("never")]
    struct Never;

    impl Actor for Node {
        type Message = ();
        type Report = ();
        type Error = Never;
        fn id(&self) -> ActorId {
            self.0
        }
        fn neighbours(&self) -> &[ActorId] {
            &self.1
        }
        fn start(&mut self) -> Result<Outbox<()>, Never> {
            Ok(Vec::new())
        }
        fn step(&mut self, _: u64, _: Inbox<()>) -> Result<StepOutput<(), ()>, Never> {
            Ok(StepOutput {
                outbox: Vec::new(),
                report: None,
            })
        }
        fn load(&self) -> f64 {
            0.0
        }
    }

    /// Actors as `(id, neighbours)`.
    type Nodes<'a> = &'a [(ActorId, &'a [ActorId])];

    fn topo(nodes: Nodes<'_>) -> Result<Topology, String> {
        let actors: Vec<Node> = nodes.iter().map(|(i, n)| Node(*i, n.to_vec())).collect();
        Topology::new(&actors)
    }

    #[test]
    fn links_point_back() {
        let t = topo(&[(1, &[4, 7]), (4, &[1]), (7, &[1])]).expect("valid topology");
        assert_eq!(t.len(), 3);
        assert_eq!(t.links(0), &[(1, 0), (2, 0)]);
        assert_eq!(t.links(2), &[(0, 1)]);
    }

    #[test]
    fn rejects_bad_lists() {
        let cases: &[(Nodes<'_>, &str)] = &[
            (&[(1, &[]), (1, &[])], "duplicate actor id 1"),
            (&[(1, &[2]), (2, &[])], "asymmetric"),
            (&[(1, &[3]), (2, &[])], "not an actor of this run"),
            (&[(1, &[1])], "itself"),
            (
                &[(1, &[3, 2]), (2, &[1]), (3, &[1])],
                "not strictly ascending",
            ),
            (&[(1, &[2, 2]), (2, &[1])], "not strictly ascending"),
        ];
        for (nodes, want) in cases {
            let err = topo(nodes).expect_err("topology should be rejected");
            assert!(err.contains(want), "{err:?} should contain {want:?}");
        }
    }

    #[test]
    fn route_checks_outbox() {
        let t = topo(&[(1, &[2, 3]), (2, &[1]), (3, &[1])]).expect("valid topology");
        assert_eq!(t.route(0, vec![(3, 'c'), (2, 'b')]), Ok(vec!['b', 'c']));
        let missing = t.route(0, vec![(3, 'c')]).expect_err("missing message");
        assert!(missing.contains("[2]"), "{missing}");
        let dup = t.route(0, vec![(2, 'b'), (3, 'c'), (2, 'x')]);
        assert!(dup.expect_err("duplicate").contains("more than one"));
        let stray = t.route(0, vec![(2, 'b'), (3, 'c'), (9, 'x')]);
        assert!(stray.expect_err("stray").contains("not a neighbour"));
    }
}
