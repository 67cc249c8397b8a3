"""The assembly sheet: an exploded view of the chopped pieces with their numbers (SVG) and the
table of assembly steps (HTML), drawn headless from the pieces' tessellations with numpy alone
(as text: cad.writers writes them).

The view is an orthographic projection, flat-shaded and painted far to near (painter's
algorithm). There is no depth buffer, so triangles that interpenetrate may overlap wrongly; the
pieces of an exploded view rarely do."""

import html

import numpy as np

# Light fills, one per piece number (cycling): shading only darkens them, and the black-on-white
# number labels read on any of them.
PALETTE = np.array([(166, 206, 227), (178, 223, 138), (251, 154, 153), (253, 191, 111),
                    (202, 178, 214), (255, 255, 153), (141, 211, 199), (252, 205, 229),
                    (190, 186, 218), (217, 217, 217), (204, 235, 197), (255, 237, 111)], float)
AMBIENT = 0.35          # what a face turned away from the light keeps of its colour
MARGIN, TITLE_PX, FONT_PX = 24, 44, 15
CONNECTOR_NAMES = {"pentagon": ("pentagon peg", "pentagon pegs"), "key": ("key", "keys"),
                   "dowel": ("dowel pin", "dowel pins")}


def _camera(view):
    """Unit vector towards the eye, and the page's right and up directions (z up on the page)."""
    eye = np.asarray(view, float)
    eye = eye / np.linalg.norm(eye)
    right = np.cross((0.0, 0.0, 1.0), eye)
    if np.linalg.norm(right) < 1e-9:        # looking along z: x goes to the right
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    return eye, right, np.cross(eye, right)


def _normals(vertices, faces):
    """Unnormalised face normals (right-handed winding: outward for an outward-wound mesh)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def _flat(points, right, up):
    """Page coordinates before fitting: right, and down (SVG's y grows downwards)."""
    return np.column_stack([points @ right, -(points @ up)])


def _front(vertices, faces, eye):
    """The faces turned towards the eye: back faces of a closed piece are always hidden."""
    return faces[_normals(vertices, faces) @ eye > 0]


def _cluster(vertices, owner, faces, cell):
    """Vertex clustering: the vertices of one piece in one grid cell merge at their mean;
    triangles left with fewer than three corners vanish and duplicates go."""
    keys = np.column_stack([owner, np.floor(vertices / cell).astype(np.int64)])
    unique, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    merged = np.column_stack([np.bincount(inverse, vertices[:, k]) for k in range(3)])
    faces = inverse[faces]
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
                  & (faces[:, 2] != faces[:, 0])]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    return merged / counts[:, None], unique[:, 0], faces[np.sort(first)]


def _reduce(vertices, owner, faces, eye, max_triangles):
    """Coarsen the visible faces by vertex clustering, searching the grid's cell size (doubling
    or halving, then bisecting) for the finest grid that leaves at most max_triangles facing the
    eye. The count is not strictly monotonic in the cell size, so the search keeps the finest
    grid seen to fit, and stops within 10% of the budget or after a dozen tries."""
    area = 0.5 * np.linalg.norm(_normals(vertices, faces), axis=1).sum()
    cell = np.sqrt(2.0 * area / max_triangles)   # cells of about two triangles of visible area
    too_fine, best, tries = 0.0, None, 0
    while True:
        v, o, f = _cluster(vertices, owner, faces, cell)
        f = _front(v, f, eye)
        tries += 1
        if len(f) <= max_triangles:
            if best is None or len(f) > len(best[2]):
                best = v, o, f
            fits = cell
            if len(f) >= 0.9 * max_triangles or tries >= 12:
                return best
        else:
            too_fine = cell
        cell = 2 * cell if best is None else cell / 2 if too_fine == 0 else np.sqrt(too_fine * fits)


def sheet_svg(pieces, title, view=(1.0, -1.0, 0.8), size_px=(1000, 750), max_triangles=40000):
    """The SVG text of the exploded view of `pieces`, seen orthographically from direction `view`
    (the eye looks along -view, z up on the page), fitted into size_px with a margin.

    pieces: list of dicts {"number": int, "label": str, "vertices": (n, 3), "faces": (m, 3),
    "offset": (3,)}: each piece's tessellation as it sits in the assembled model and the
    translation that explodes it (only the numbers are drawn; "label" is not used). Each piece is
    drawn moved by its offset in PALETTE[number % len(PALETTE)], Lambert-shaded per face, back
    faces culled, all pieces' triangles together painted far to near; then each number in a white
    circle at the projection of its piece's (area-weighted, offset) surface centroid, on top.

    When more than max_triangles triangles face the eye, the visible surface is coarsened by
    vertex clustering on a uniform 3-D grid (per piece, so pieces never fuse): the finest grid
    found that leaves at most max_triangles (see _reduce). That keeps a closed-looking surface
    and the silhouette to within a grid cell, where dropping small triangles would leave holes.
    About 90 bytes per triangle: the default keeps the SVG under ~4 MB."""
    eye, right, up = _camera(view)
    width, height = size_px
    vertices, faces, owner, centres = [np.zeros((0, 3))], [np.zeros((0, 3), np.int64)], [], []
    base = 0
    for i, piece in enumerate(pieces):
        offset = np.asarray(piece["offset"], float)
        v = np.asarray(piece["vertices"], float).reshape(-1, 3) + offset
        f = np.asarray(piece["faces"], np.int64).reshape(-1, 3)
        weight = 0.5 * np.linalg.norm(_normals(v, f), axis=1)
        centres.append(weight @ v[f].mean(axis=1) / weight.sum() if weight.sum() > 0
                       else v.mean(axis=0) if len(v) else offset)
        vertices.append(v)
        faces.append(f + base)
        owner.append(np.full(len(v), i))
        base += len(v)
    vertices, owner = np.concatenate(vertices), np.concatenate([np.zeros(0, np.int64)] + owner)
    faces = _front(vertices, np.concatenate(faces), eye)
    if len(faces) > max_triangles:
        vertices, owner, faces = _reduce(vertices, owner, faces, eye, max_triangles)

    # Flat shading, lit from above and over the left shoulder, so that the three visible sides
    # of a box get three clearly different shades.
    light = 2.0 * eye + up - 0.5 * right
    normals = _normals(vertices, faces)
    lambert = np.clip(normals @ (light / np.linalg.norm(light))
                      / np.linalg.norm(normals, axis=1), 0.0, 1.0)
    numbers = np.array([int(p["number"]) for p in pieces], np.int64)
    colour = PALETTE[numbers[owner[faces[:, 0]]] % len(PALETTE)]
    rgb = np.rint(colour * (AMBIENT + (1 - AMBIENT) * lambert)[:, None]).astype(int)
    order = np.argsort(vertices[faces].mean(axis=1) @ eye, kind="stable")     # far first

    # Fit what is drawn, and the label centres, into the page below the title line.
    centres = np.array(centres).reshape(-1, 3)
    used = np.concatenate([_flat(vertices[np.unique(faces)], right, up), _flat(centres, right, up)])
    low, high = (used.min(axis=0), used.max(axis=0)) if len(used) else (np.zeros(2), np.ones(2))
    box = np.array([width - 2 * MARGIN, height - 2 * MARGIN - TITLE_PX], float)
    scale = min(box / np.maximum(high - low, 1e-9))
    shift = np.array([MARGIN, MARGIN + TITLE_PX]) + (box - scale * (high - low)) / 2 - scale * low
    page = _flat(vertices, right, up) * scale + shift
    labels = _flat(centres, right, up) * scale + shift

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="sans-serif">',
           f'<text class="title" x="{width / 2:.1f}" y="{MARGIN + 16}" text-anchor="middle" '
           f'font-size="20" font-weight="bold">{html.escape(str(title))}</text>',
           # A same-colour hairline closes the anti-aliasing seams between adjacent triangles.
           '<g class="pieces" stroke-width="0.6" stroke-linejoin="round">']
    for points, shade in zip(page[faces[order]].reshape(-1, 6), rgb[order]):
        fill = "#%02x%02x%02x" % tuple(shade)
        out.append('<polygon points="%.1f,%.1f %.1f,%.1f %.1f,%.1f" fill="%s" stroke="%s"/>'
                   % (*points, fill, fill))
    out.append(f'</g>\n<g class="labels" font-size="{FONT_PX}" font-weight="bold" '
               'text-anchor="middle">')
    for number, (x, y) in zip(numbers, labels):
        text = str(number)
        out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{6 + 4.5 * len(text):.1f}" '
                   f'fill="#ffffff" stroke="#222222" stroke-width="1.5"/>'
                   f'<text x="{x:.1f}" y="{y + 0.36 * FONT_PX:.1f}" fill="#222222">{text}</text>')
    out.append('</g>\n</svg>\n')
    return "\n".join(out)


def connectors_text(connectors):
    """{"pentagon": 3, "key": 1} -> "3 pentagon pegs, 1 key"; no connectors -> "—"."""
    parts = []
    for kind, count in connectors.items():
        if count:
            one, many = CONNECTOR_NAMES.get(kind, (kind, kind + "s"))
            parts.append(f"{count} {one if count == 1 else many}")
    return ", ".join(parts) or "—"


def sheet_html(svg_text, steps, title, notes=()):
    """An HTML page: the SVG inline, then one table row per step (Step, Cut, Joins, Connectors,
    Glued sections) and the `notes` as paragraphs below. steps: list of dicts {"step": int,
    "cut": str, "joins": [str, str], "connectors": {type: count}, "glued": int}."""
    rows = ["<tr><th>Step</th><th>Cut</th><th>Joins</th><th>Connectors</th>"
            "<th>Glued sections</th></tr>"]
    for s in steps:
        cells = (s["step"], s.get("cut", ""), " + ".join(str(j) for j in s.get("joins", ())),
                 connectors_text(s.get("connectors") or {}), s.get("glued") or "—")
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    return "\n".join([
        '<!DOCTYPE html>', '<html lang="en">', '<head>', '<meta charset="utf-8">',
        f'<title>{html.escape(str(title))}</title>',
        '<style>body{font-family:sans-serif;margin:1.5em} table{border-collapse:collapse;'
        'margin-top:1em} th,td{border:1px solid #999;padding:.3em .8em;text-align:left} '
        'th{background:#eee}</style>', '</head>', '<body>', svg_text.strip(),
        '<table>', *rows, '</table>', *(f'<p>{html.escape(str(n))}</p>' for n in notes),
        '</body>', '</html>', ''])

