"""The page's layout: controls docked left, the 3D scene in the middle, the plots docked right.

At 1280x800 and at 1600x1000 the scene and the first plots share the first view, with nothing
to scroll: viser's control panel is docked to the left edge (status badges on top, then the
controls in tabs, one screen each), and a second panel holding the live plots is docked to the
right edge, in two tabs (``errors``: ||xi|| and each e_j in its band; ``torques, delays``). The
3D canvas fills what is between them. Both widths are fixed in CSS pixels
(``[layout]`` of ``dashboard.toml``); a user can still drag a panel's edge, minimise or
undock it, as viser allows.

The control panel's width is best one of viser's theme widths (:data:`THEME_WIDTHS`): a page
docks it at the theme's width and then applies ``set_width``, and viser 1.1's page sometimes
misses the second step on load (seen in Chromium: 1 page in 3 opened 320 px wide with the
theme at 256 px and ``set_width(300)``), so a page's panel, and the scene beside it, had one
of two widths. With the theme at the width set, every page shows the same.

Tabs of the control panel, in order: ``Run`` (pause/resume/reset, demo motion, record and
download, speed, F_h and the handle), ``Channel`` (delays, jitter, loss), ``Gains`` (the
controller and its gains) and ``Setup`` (envelope, torque limit, single steps, scenario).
"""

from __future__ import annotations

import viser

TABS = ("Run", "Channel", "Gains", "Setup")
#: viser's control panel widths by theme name, px (16 px em: 16, 20, 24 em).
THEME_WIDTHS = {"small": 256, "medium": 320, "large": 384}
PLOT_TABS = {"errors": viser.Icon.CHART_LINE, "torques, delays": viser.Icon.CHART_DOTS}


class Layout:
    """The two docked panels and the containers the dashboard's parts are built in.

    ``tabs[name]`` is a tab of the control panel and ``plots`` the plot panel's tab: enter
    one (``with layout.tabs["Run"]:``) to add GUI elements to it.
    """

    def __init__(
        self, server: viser.ViserServer, controls_width: float, plots_width: float
    ) -> None:
        gui = server.gui
        theme = min(THEME_WIDTHS, key=lambda name: abs(THEME_WIDTHS[name] - controls_width))
        gui.configure_theme(control_width=theme, show_share_button=False)
        gui.set_panel_label("teleop-live")
        gui.main_panel.dock_left()
        gui.main_panel.set_width(controls_width)
        self.tab_group = gui.add_tab_group(order=10)
        self.tabs: dict[str, viser.GuiTabHandle] = {
            name: self.tab_group.add_tab(name) for name in TABS
        }
        self.plot_panel = gui.add_panel()
        self.plots: dict[str, viser.GuiTabHandle] = {
            name: self.plot_panel.add_tab(name, icon) for name, icon in PLOT_TABS.items()
        }
        """The plot panel's tabs: ||xi|| and the errors in their bands first, then the torques
        and delays (a hidden tab's charts cost the browser nothing to redraw)."""
        self.plot_panel.dock_right()
        self.plot_panel.set_width(plots_width)
