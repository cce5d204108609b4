//! [`TickBuffer`]: a node's inputs buffered by tick, so that it acts on tick `k` only once they are all
//! there, whatever their arrival order; stale and far-ahead payloads are refused ([`SlotRefusal`]).

use crate::message::Tick;
use std::collections::BTreeMap;

/// Inputs buffered by tick. A node acts on tick `next` only, once its slot is complete; a payload
/// for a tick already acted on is stale, a second payload for a filled slot a duplicate.
#[derive(Debug)]
pub struct TickBuffer<S> {
    next: Tick,
    slots: BTreeMap<Tick, S>,
    /// Bound on how far ahead of `next` a payload may be (a forged far-future tick would
    /// otherwise grow the buffer without limit).
    max_ahead: Tick,
}

/// Why [`TickBuffer::slot`] refused a payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotRefusal {
    Stale,
    TooFarAhead,
}

impl<S: Default> TickBuffer<S> {
    pub fn new(max_ahead: Tick) -> Self {
        Self { next: 0, slots: BTreeMap::new(), max_ahead }
    }

    pub fn next_tick(&self) -> Tick {
        self.next
    }

    /// The slot of `tick`, created empty if needed.
    pub fn slot(&mut self, tick: Tick) -> Result<&mut S, SlotRefusal> {
        if tick < self.next {
            return Err(SlotRefusal::Stale);
        }
        if tick - self.next > self.max_ahead {
            return Err(SlotRefusal::TooFarAhead);
        }
        Ok(self.slots.entry(tick).or_default())
    }

    pub fn peek_next(&self) -> Option<&S> {
        self.slots.get(&self.next)
    }

    /// Removes the slot of the next tick and advances.
    pub fn take_next(&mut self) -> (Tick, S) {
        let tick = self.next;
        self.next += 1;
        (tick, self.slots.remove(&tick).unwrap_or_default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_fill_out_of_order_and_refuse_stale_ticks() {
        let mut b: TickBuffer<Vec<u8>> = TickBuffer::new(10);
        b.slot(1).unwrap().push(1);
        b.slot(0).unwrap().push(0);
        assert_eq!(b.take_next(), (0, vec![0]));
        assert_eq!(b.slot(0).unwrap_err(), SlotRefusal::Stale);
        assert_eq!(b.peek_next(), Some(&vec![1]));
        assert_eq!(b.slot(12).unwrap_err(), SlotRefusal::TooFarAhead);
    }
}
