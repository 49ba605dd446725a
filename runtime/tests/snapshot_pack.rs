//! Packing actors for migration and checkpoints: round trips, and unpacking arbitrary bytes
//! never panics.

mod common;

use common::{grid, Cell, Fault};
use grainflow_runtime::{pack, unpack, SnapshotError};
use proptest::prelude::*;

#[test]
fn cell_round_trips() {
    for mut cell in grid(3, 2) {
        cell.fault = Some(Fault::Duplicate(5));
        cell.value = -0.0;
        let bytes = pack(&cell).expect("pack");
        let back: Cell = unpack(&bytes).expect("unpack");
        assert_eq!(back, cell);
        assert_eq!(back.value.to_bits(), cell.value.to_bits());
    }
}

#[test]
fn trailing_and_truncated_bytes_are_errors() {
    let cell = grid(2, 2).remove(0);
    let mut bytes = pack(&cell).expect("pack");
    bytes.push(0);
    assert!(matches!(
        unpack::<Cell>(&bytes),
        Err(SnapshotError::Trailing(1))
    ));
    bytes.truncate(bytes.len() - 3);
    assert!(matches!(
        unpack::<Cell>(&bytes),
        Err(SnapshotError::Decode(_))
    ));
}

proptest! {
    #[test]
    fn unpacking_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = unpack::<Cell>(&bytes);
    }

    #[test]
    fn values_round_trip(value in any::<f64>(), work in any::<u32>(), n in proptest::collection::vec(any::<u32>(), 0..8)) {
        let mut cell = grid(1, 1).remove(0);
        cell.value = value;
        cell.work = work;
        cell.neighbours = n;
        let back: Cell = unpack(&pack(&cell).expect("pack")).expect("unpack");
        prop_assert_eq!(back.value.to_bits(), value.to_bits());
        prop_assert_eq!(back.neighbours, cell.neighbours);
        prop_assert_eq!(back.work, work);
    }
}
