//! Load-balancing strategies and the load model on small synthetic cases.

use grainflow_runtime::balance::{
    contiguous_placement, grid_neighbours, snake_order, strategy_by_name, BalanceView, LoadModel,
    Move, Refine, Runs, Strategy, WindowLoad,
};

/// A chain of blocks `0..n` (grid `n×1×1`, order = ids) with everything a view needs.
struct Case {
    placement: Vec<u32>,
    order: Vec<u32>,
    cost: Vec<f64>,
    slowdown: Vec<f64>,
    neighbours: Vec<Vec<u32>>,
    migration: Vec<f64>,
    remaining: u64,
    cap: usize,
}

impl Case {
    fn chain(cost: Vec<f64>, placement: Vec<u32>, workers: u32) -> Self {
        let n = cost.len() as u32;
        Case {
            order: (0..n).collect(),
            neighbours: grid_neighbours([n, 1, 1]),
            migration: vec![0.01; n as usize],
            slowdown: vec![1.0; workers as usize],
            remaining: 10_000,
            cap: 1000,
            cost,
            placement,
        }
    }

    fn view(&self) -> BalanceView<'_> {
        BalanceView {
            workers: self.slowdown.len() as u32,
            placement: &self.placement,
            order: &self.order,
            cost: &self.cost,
            slowdown: &self.slowdown,
            neighbours: &self.neighbours,
            remaining_steps: self.remaining,
            migration_cost: &self.migration,
            max_moves: self.cap,
        }
    }

    fn plan(&self, s: &mut dyn Strategy) -> Vec<Move> {
        let v = self.view();
        v.validate().expect("a consistent view");
        let moves = s.plan(&v);
        for m in &moves {
            assert_eq!(
                self.placement[m.block as usize], m.from,
                "{m:?} is not from the block's worker"
            );
            assert_ne!(m.from, m.to);
        }
        let mut blocks: Vec<u32> = moves.iter().map(|m| m.block).collect();
        blocks.sort_unstable();
        blocks.dedup();
        assert_eq!(blocks.len(), moves.len(), "a block moves at most once");
        moves
    }

    fn after(&self, moves: &[Move]) -> Vec<u32> {
        let mut p = self.placement.clone();
        for m in moves {
            p[m.block as usize] = m.to;
        }
        p
    }

    fn max_time(&self, placement: &[u32]) -> f64 {
        self.view()
            .worker_times(placement)
            .into_iter()
            .fold(0.0, f64::max)
    }
}

/// 24 blocks on 4 workers in runs of 6, the load piled into the first 8 blocks.
fn skewed() -> Case {
    let cost: Vec<f64> = (0..24).map(|b| if b < 8 { 1e-3 } else { 1e-4 }).collect();
    Case::chain(cost, (0..24).map(|b| b / 6).collect(), 4)
}

fn contiguous(order: &[u32], placement: &[u32]) -> bool {
    let along: Vec<u32> = order.iter().map(|&b| placement[b as usize]).collect();
    let mut seen = std::collections::HashSet::new();
    along
        .iter()
        .enumerate()
        .all(|(i, w)| (i > 0 && along[i - 1] == *w) || seen.insert(*w))
}

#[test]
fn balance_none_never_moves() {
    let mut none = strategy_by_name("none").expect("none exists");
    let mut case = skewed();
    assert!(case.plan(none.as_mut()).is_empty());
    case.migration.fill(0.0);
    case.slowdown[0] = 5.0;
    assert!(case.plan(none.as_mut()).is_empty());
}

#[test]
fn balance_runs_keeps_runs_contiguous_and_lowers_the_max_on_a_skewed_case() {
    let case = skewed();
    let moves = case.plan(&mut Runs);
    assert!(!moves.is_empty());
    let after = case.after(&moves);
    assert!(
        contiguous(&case.order, &after),
        "runs broke contiguity: {after:?}"
    );
    let (before, now) = (case.max_time(&case.placement), case.max_time(&after));
    assert!(now < 0.6 * before, "max {before} -> {now}");
    // Every move goes to the adjacent run along the order.
    for m in &moves {
        assert_eq!(m.from.abs_diff(m.to), 1, "{m:?}");
    }
}

#[test]
fn balance_runs_balances_a_snake_ordered_grid_with_a_slow_worker() {
    let dims = [4, 4, 2];
    let order = snake_order(dims);
    let cost: Vec<f64> = (0..32).map(|b| 1e-4 * (1.0 + (b % 5) as f64)).collect();
    let placement = contiguous_placement(&order, &cost, &[1.0; 4], 4);
    let mut case = Case::chain(cost, placement, 4);
    case.order = order;
    case.neighbours = grid_neighbours(dims);
    case.slowdown[2] = 2.0;
    let moves = case.plan(&mut Runs);
    let after = case.after(&moves);
    assert!(contiguous(&case.order, &after));
    let times = case.view().worker_times(&after);
    let mean = times.iter().sum::<f64>() / 4.0;
    assert!(case.max_time(&after) < case.max_time(&case.placement));
    assert!(case.max_time(&after) / mean < 1.15, "{times:?}");
}

#[test]
fn balance_refine_moves_load_from_the_most_to_the_least_loaded_worker() {
    // Worker 0 is overloaded, worker 2 is the least loaded, worker 1 in between.
    let cost = vec![4e-4, 4e-4, 4e-4, 4e-4, 3e-4, 3e-4, 1e-4, 1e-4];
    let case = Case::chain(cost, vec![0, 0, 0, 0, 1, 1, 2, 2], 3);
    let moves = case.plan(&mut Refine);
    assert!(!moves.is_empty());
    assert_eq!((moves[0].from, moves[0].to), (0, 2), "{moves:?}");
    // Times 16:6:2 (×1e-4 s) become 8:8:8 in 4 moves (of 8 blocks), the first the biggest.
    let after = case.after(&moves);
    let times = case.view().worker_times(&after);
    assert!(case.max_time(&after) < 8.01e-4, "{times:?}");
    assert!(moves.len() <= 4, "refine should move few blocks: {moves:?}");
}

#[test]
fn balance_refine_prefers_blocks_whose_neighbours_are_on_the_destination() {
    // Chain 0..6: worker 0 holds 0, 1, 2 and 5 (5's only neighbour, 4, is on worker 1);
    // worker 1 holds 3, 4. Blocks 2 and 5 cost the same; 5 sits among worker 1's blocks.
    let cost = vec![3e-4, 3e-4, 2e-4, 1e-4, 1e-4, 2e-4];
    let case = Case::chain(cost, vec![0, 0, 0, 1, 1, 0], 2);
    let moves = case.plan(&mut Refine);
    assert_eq!(moves.first().map(|m| m.block), Some(5), "{moves:?}");
}

#[test]
fn balance_no_move_when_the_gain_is_below_the_migration_cost() {
    for name in ["runs", "refine"] {
        let mut s = strategy_by_name(name).expect("known");
        let mut case = skewed();
        assert!(
            !case.plan(s.as_mut()).is_empty(),
            "{name} should move with a long horizon"
        );
        // The best possible gain is under 5e-3 s per step: 1 step left cannot pay 10 ms.
        case.remaining = 1;
        assert!(case.plan(s.as_mut()).is_empty(), "{name} moved for no gain");
        case.remaining = 10_000;
        case.migration.fill(1e6);
        assert!(
            case.plan(s.as_mut()).is_empty(),
            "{name} moved despite the cost"
        );
    }
}

#[test]
fn balance_moves_respect_the_cap() {
    for name in ["runs", "refine"] {
        let mut s = strategy_by_name(name).expect("known");
        let mut case = skewed();
        let free = case.plan(s.as_mut()).len();
        assert!(free > 2, "{name}: {free} moves uncapped");
        for cap in [0, 1, 2] {
            case.cap = cap;
            let moves = case.plan(s.as_mut());
            assert!(
                moves.len() <= cap,
                "{name}: {} moves for a cap of {cap}",
                moves.len()
            );
        }
        case.cap = 2;
        let moves = case.plan(s.as_mut());
        assert!(
            case.max_time(&case.after(&moves)) < case.max_time(&case.placement),
            "{name}"
        );
    }
}

/// Made-up measurements: blocks of varied particles and contacts on 2 workers, worker 1 at
/// `slow`, 3 % noise.
fn measured(window: u64, slow: f64, placement: &[u32]) -> WindowLoad {
    let n = placement.len();
    let mut load = WindowLoad::zeroed(10, n, 2);
    for (b, &w) in placement.iter().enumerate() {
        let p = 200 + ((b * 37 + window as usize * 11) % 101) * 8;
        let c = ((b * 53 + 7) % 89) * 20;
        let jitter =
            1.0 + 0.03 * (((b as u64 * 2654435761 + window * 97) % 1000) as f64 / 500.0 - 1.0);
        let t = (1e-5 + 2e-7 * p as f64 + 5e-7 * c as f64) * 10.0 * jitter;
        load.block_seconds[b] = t * if w == 1 { slow } else { 1.0 };
        load.worker_seconds[w as usize] += load.block_seconds[b];
        load.particles[b] = p as u64;
        load.contacts[b] = c as u64;
    }
    load
}

#[test]
fn balance_speed_factors_recover_a_slowdown_of_two_within_ten_percent() {
    // Contiguous halves, so the slow worker's blocks are not the same as the fast one's.
    let placement: Vec<u32> = (0..32).map(|b| u32::from(b >= 16)).collect();
    let mut model = LoadModel::new(32, 2, 5);
    for window in 0..6 {
        model.observe(&measured(window, 2.0, &placement), &placement);
    }
    let s = model.slowdowns();
    assert_eq!(s[0], 1.0);
    assert!((s[1] - 2.0).abs() < 0.2, "slowdowns {s:?}");
    // The intrinsic cost of a block on the slow worker is its time divided by 2.
    let last = measured(5, 2.0, &placement);
    let direct = last.block_seconds[20] / 10.0 / 2.0;
    assert!((model.predict(20, 0) / direct - 1.0).abs() < 0.15);
    assert!((model.predict(20, 1) / model.predict(20, 0) - s[1]).abs() < 1e-12);
}

#[test]
fn balance_model_predicts_the_median_of_the_last_n_windows() {
    let placement = vec![0, 0];
    let mut model = LoadModel::new(2, 1, 3);
    for t in [1.0, 100.0, 2.0, 3.0, 50.0] {
        let mut load = WindowLoad::zeroed(2, 2, 1);
        load.block_seconds = vec![t, 2.0 * t];
        model.observe(&load, &placement);
    }
    // The last 3 windows: 2, 3, 50 → median 3 s over 2 steps.
    assert_eq!(model.windows(), 3);
    assert_eq!(model.intrinsic_costs(), &[1.5, 3.0]);
    assert_eq!(model.slowdowns(), &[1.0]);
}
