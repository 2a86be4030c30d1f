"""Breadth-first search for the height field over the void graph."""
import numpy as np
from numba import njit


@njit(cache=True)
def height_bfs(void_ptr, void_corners, void_of, corner_image, half_shift, half_force, origin):
    """Heights of the voids placed by a BFS spanning tree of the dual.

    Crossing the edge of half-edge ``h`` counterclockwise around its grain,
    from void ``void_of[h ^ 1]`` to void ``void_of[h]``, the height rises by
    ``half_force[h]``. The BFS places a copy of every void reached at an image
    ``image`` (relative to the void's own frame) so that tree edges join
    adjacent copies.

    Returns
    -------
    height : (F, 2) float64
        Height of each placed copy (origin void: 0).
    image : (F, 2) int64
        Image of each placed copy.
    reached : (F,) bool
    tree : (E,) bool
        Edges of the spanning tree.
    """
    nf = void_ptr.shape[0] - 1
    height = np.zeros((nf, 2), np.float64)
    image = np.zeros((nf, 2), np.int64)
    reached = np.zeros(nf, np.bool_)
    tree = np.zeros(void_of.shape[0] // 2, np.bool_)
    queue = np.empty(nf, np.int64)
    queue[0] = origin
    reached[origin] = True
    head = 0
    tail = 1
    while head < tail:
        a = queue[head]
        head += 1
        for k in range(void_ptr[a], void_ptr[a + 1]):
            h = void_corners[k]
            t = h ^ 1
            b = void_of[t]
            if reached[b]:
                continue
            reached[b] = True
            tree[h >> 1] = True
            # h's grain sits at corner_image[h] in a's frame; the far grain one shift on;
            # b's copy next to it is offset by minus that grain's image in b's frame
            image[b, 0] = image[a, 0] + corner_image[h, 0] + half_shift[h, 0] - corner_image[t, 0]
            image[b, 1] = image[a, 1] + corner_image[h, 1] + half_shift[h, 1] - corner_image[t, 1]
            height[b, 0] = height[a, 0] - half_force[h, 0]
            height[b, 1] = height[a, 1] - half_force[h, 1]
            queue[tail] = b
            tail += 1
    return height, image, reached, tree
