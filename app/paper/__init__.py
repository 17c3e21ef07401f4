"""The paper's study: Table 1, Figure 8 and the readings of its unstated details."""
