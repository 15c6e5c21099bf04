// Test harness only: render Pelt exports with three.js in headless Chromium.
//   node harness/render.mjs JOBS.json      (JOBS: a list of jobs; see page.html's renderJob)
// Each job names a folder ("dir") served at /files/ and writes its image to "out" (PNG, straight RGBA).
// Serves on 127.0.0.1 only. Chromium: $CHROMIUM, else /usr/bin/chromium (Debian's package).
import { createServer } from "node:http";
import { readFile, writeFile } from "node:fs/promises";
import { extname, join, normalize, resolve, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const engine = resolve(dirname(fileURLToPath(import.meta.url)), "..");
const jobs = JSON.parse(await readFile(process.argv[2], "utf8"));
const types = { ".html": "text/html", ".js": "text/javascript", ".mjs": "text/javascript", ".png": "image/png",
                ".glb": "model/gltf-binary", ".json": "application/json" };
let files = null;   // the folder /files/ serves (the current job's)

function inside(root, rel) {
  const path = normalize(join(root, decodeURIComponent(rel)));
  return path.startsWith(root) ? path : null;
}

const server = createServer(async (req, res) => {
  const url = new URL(req.url, "http://127.0.0.1");
  let path = null;
  if (url.pathname.startsWith("/engine/")) path = inside(engine, url.pathname.slice(8));
  else if (url.pathname.startsWith("/files/") && files) path = inside(files, url.pathname.slice(7));
  try {
    if (!path) throw new Error("outside");
    const body = await readFile(path);
    res.writeHead(200, { "content-type": types[extname(path)] || "application/octet-stream" });
    res.end(body);
  } catch {
    res.writeHead(404);
    res.end();
  }
});
await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
const port = server.address().port;
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-sandbox"],
});
const results = [];
try {
  for (const job of jobs) {
    files = resolve(job.dir);
    const page = await browser.newPage();
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    // (a failed load is reported with its address below; the favicon Chromium asks for is not ours)
    // (nor are the driver's performance notes, such as a stall for readPixels)
    const benign = (t) => t.startsWith("Failed to load resource") || /GL Driver Message \(OpenGL, Performance/.test(t);
    page.on("console", (m) => { if ((m.type() === "error" || m.type() === "warning") && !benign(m.text())) errors.push(m.text()); });
    page.on("requestfailed", (r) => errors.push(`failed: ${r.url()}`));
    page.on("response", (r) => { if (r.status() >= 400 && !r.url().endsWith("/favicon.ico")) errors.push(`${r.status()}: ${r.url()}`); });
    await page.goto(`http://127.0.0.1:${port}/engine/harness/page.html`);
    await page.waitForFunction(() => window.harnessReady === true);
    const result = await page.evaluate((j) => window.renderJob(j), { ...job, glb: `/files/${job.glb}` });
    await writeFile(job.out, Buffer.from(result.png.split(",")[1], "base64"));
    delete result.png;
    results.push({ ...result, errors });
    await page.close();
  }
} finally {
  await browser.close();
  server.close();
}
process.stdout.write(JSON.stringify(results) + "\n");
