"""Analysis of measured results, apart from drawing them (explorenav.figures draws what this gives).

  curves   the curve catalogue of the paper's figures (CURVES, SEEDED) and Results, which reads summaries per curve
  claims   the paper's claims, judged from the results with a sign test over houses; claims.md / claims.csv
  horizon  where an explorer's coverage stops growing over an episode, and why: windows of steps, rooms, revisits (probe horizon)
"""
