"""`rnsqp bench`: what one control tick costs, measured against peers (never asserted in tests)."""
