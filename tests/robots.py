"""The robots the tests share: the paper's (Table I) and a printer-sized one
(a hanging effector, gravity along -z, as on a 3-D printer)."""

import lindelta as ld

PAPER = ld.RobotParams.paper()
PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
