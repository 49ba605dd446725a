//! Up-front validation of a run's topology (ids and neighbour lists), and routing of each
//! outbox against it.
//!
//! The executor works on dense indices (an actor's position in the id-sorted list), so the
//! topology also precomputes, for every actor and every neighbour, where that neighbour keeps
//! the actor in its own (ascending) list: delivering a message is then two array look-ups.
//!
//! A distributed worker runs only part of the actors: [`Topology::partial`] builds the graph
//! of its own actors, in which a neighbour placed on another node is a [`Link::Remote`].

use crate::actor::{Actor, ActorId, Outbox};

/// Where a neighbour of an actor runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Link {
    /// In this executor: its dense index, and the position of the actor in its list.
    Local {
        /// The neighbour's dense index.
        index: usize,
        /// The actor's position in the neighbour's (ascending) list.
        back: usize,
    },
    /// On another node (a distributed worker), by node id.
    Remote {
        /// The node that runs the neighbour.
        node: u32,
    },
}

/// The validated neighbour graph of a run, indexed by dense actor index.
#[derive(Debug)]
pub(crate) struct Topology {
    /// Actor ids, ascending; position = dense index.
    ids: Vec<ActorId>,
    /// Neighbour ids of each actor, ascending.
    neighbours: Vec<Vec<ActorId>>,
    /// For each actor and neighbour position `k`: where that neighbour runs.
    links: Vec<Vec<Link>>,
}

impl Topology {
    /// Validates the actors' ids and neighbour lists. `actors` must be sorted by id.
    ///
    /// Checks: ids unique; each list strictly ascending, without the actor itself, naming
    /// only actors of the run; and symmetric (`a` lists `b` iff `b` lists `a`).
    pub(crate) fn new<A: Actor>(actors: &[A]) -> Result<Self, String> {
        let ids: Vec<ActorId> = actors.iter().map(Actor::id).collect();
        let neighbours: Vec<Vec<ActorId>> =
            actors.iter().map(|a| a.neighbours().to_vec()).collect();
        Self::check(&ids, &neighbours, |n| ids.binary_search(&n).is_ok())?;
        Self::linked(ids, neighbours, |_| None)
    }

    /// Validates the actors that run on node `here` (sorted by id) against a placement:
    /// `locate(id)` is the node of any actor of the run. A neighbour that is not among
    /// `actors` must be placed on another node; it becomes a [`Link::Remote`]. Symmetry is
    /// checked between local actors only (the coordinator checked the whole graph).
    pub(crate) fn partial<A: Actor>(
        actors: &[A],
        here: u32,
        locate: impl Fn(ActorId) -> Option<u32>,
    ) -> Result<Self, String> {
        let ids: Vec<ActorId> = actors.iter().map(Actor::id).collect();
        let neighbours: Vec<Vec<ActorId>> =
            actors.iter().map(|a| a.neighbours().to_vec()).collect();
        Self::check(&ids, &neighbours, |id| locate(id).is_some())?;
        if let Some(&stray) = ids.iter().find(|&&id| locate(id) != Some(here)) {
            return Err(format!("actor {stray} is not placed on node {here}"));
        }
        Self::linked(ids, neighbours, |nb| {
            locate(nb).filter(|&node| node != here)
        })
    }

    /// Checks ids (sorted) and lists; `known(id)` says whether an id is an actor of the run.
    fn check(
        ids: &[ActorId],
        neighbours: &[Vec<ActorId>],
        known: impl Fn(ActorId) -> bool,
    ) -> Result<(), String> {
        if let Some(w) = ids.windows(2).find(|w| w[0] >= w[1]) {
            // Sorted input, so a non-increasing pair is a duplicate.
            return Err(format!("duplicate actor id {}", w[1]));
        }
        for (&id, list) in ids.iter().zip(neighbours) {
            if list.windows(2).any(|w| w[0] >= w[1]) {
                return Err(format!(
                    "actor {id}: neighbour list {list:?} is not strictly ascending"
                ));
            }
            if list.binary_search(&id).is_ok() {
                return Err(format!("actor {id} lists itself as a neighbour"));
            }
            if let Some(&missing) = list.iter().find(|&&n| !known(n)) {
                return Err(format!(
                    "actor {id} lists neighbour {missing}, which is not an actor of this run"
                ));
            }
        }
        Ok(())
    }

    /// Builds the links of checked lists; `remote(id)` is the node of a neighbour that is
    /// not local (`None`: it must be local).
    fn linked(
        ids: Vec<ActorId>,
        neighbours: Vec<Vec<ActorId>>,
        remote: impl Fn(ActorId) -> Option<u32>,
    ) -> Result<Self, String> {
        let mut links = Vec::with_capacity(ids.len());
        for (&id, list) in ids.iter().zip(&neighbours) {
            let mut row = Vec::with_capacity(list.len());
            for &nb in list {
                if let Some(node) = remote(nb) {
                    row.push(Link::Remote { node });
                    continue;
                }
                let Ok(j) = ids.binary_search(&nb) else {
                    return Err(format!("actor {id} lists unknown neighbour {nb}"));
                };
                let Ok(back) = neighbours[j].binary_search(&id) else {
                    return Err(format!(
                        "asymmetric neighbours: actor {id} lists {nb} but actor {nb} does not list {id}"
                    ));
                };
                row.push(Link::Local { index: j, back });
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

    /// For each neighbour position of actor `i`: where that neighbour runs.
    pub(crate) fn links(&self, i: usize) -> &[Link] {
        &self.links[i]
    }

    /// The dense index of actor `id`, if it is one of this topology's actors.
    pub(crate) fn index_of(&self, id: ActorId) -> Option<usize> {
        self.ids.binary_search(&id).ok()
    }

    /// Checks that `outbox` (from actor `i`) holds exactly one message for each neighbour and
    /// returns the messages in neighbour order.
    pub(crate) fn route<M>(&self, i: usize, outbox: Outbox<M>) -> Result<Vec<M>, String> {
        let list = &self.neighbours[i];
        // Fast path: one message per neighbour, already in neighbour order (what actors
        // usually produce). The messages are moved within the outbox's own buffer.
        if outbox.len() == list.len() && outbox.iter().zip(list).all(|((to, _), n)| to == n) {
            return Ok(outbox.into_iter().map(|(_, m)| m).collect());
        }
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
        let mut messages = Vec::with_capacity(list.len());
        messages.extend(slots.into_iter().flatten());
        Ok(messages)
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
            Ok(StepOutput::new(Vec::new(), None))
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
        let local = |index, back| Link::Local { index, back };
        assert_eq!(t.links(0), &[local(1, 0), local(2, 0)]);
        assert_eq!(t.links(2), &[local(0, 1)]);
    }

    #[test]
    fn partial_links_remote_neighbours() {
        // 1 and 7 on node 0, 4 on node 2.
        let actors = vec![Node(1, vec![4, 7]), Node(7, vec![1])];
        let locate = |id| match id {
            1 | 7 => Some(0),
            4 => Some(2),
            _ => None,
        };
        let t = Topology::partial(&actors, 0, locate).expect("valid partial topology");
        assert_eq!(
            t.links(0),
            &[Link::Remote { node: 2 }, Link::Local { index: 1, back: 0 }]
        );
        assert_eq!(t.index_of(7), Some(1));
        assert_eq!(t.index_of(4), None);
        let err = Topology::partial(&actors, 2, locate).expect_err("actors not placed here");
        assert!(err.contains("not placed on node 2"), "{err}");
        let lonely = vec![Node(1, vec![4, 7])];
        let err = Topology::partial(&lonely, 0, locate).expect_err("7 is placed here");
        assert!(err.contains("unknown neighbour 7"), "{err}");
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
