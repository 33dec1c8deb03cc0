"""uwb_node: a DW1000/DWM1001 front end publishing /uwb/cir and /uwb/range (issue 13)."""
