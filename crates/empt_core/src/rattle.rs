//! Gear-rattle analysis (thesis Ch. 4).
