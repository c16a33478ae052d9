// Downloads of the current picture and the deformed mesh, through Blob links.

export function download(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement('a');
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

/// Wavefront OBJ text of a 2-D mesh (z = 0, 1-based faces).
export function meshToObj(vertices, triangles) {
  const lines = ['# deformed mesh'];
  for (const [x, y] of vertices) lines.push(`v ${x} ${y} 0`);
  for (const [a, b, c] of triangles) lines.push(`f ${a + 1} ${b + 1} ${c + 1}`);
  return lines.join('\n') + '\n';
}

/// The same mesh as the API's mesh JSON ({"vertices", "triangles"}).
export const meshToJson = (vertices, triangles) => JSON.stringify({ vertices, triangles }) + '\n';
